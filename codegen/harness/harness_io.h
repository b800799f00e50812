/* Shared by the benchmark harnesses: write an array of doubles to a file ("-": skip). */
#ifndef TASKDSL_HARNESS_IO_H
#define TASKDSL_HARNESS_IO_H
#include <stdio.h>
#include <string.h>

/* Returns 0, or 2 (the harnesses' exit status for an I/O error) after saying why. */
static int write_doubles(const char *path, const double *data, size_t count) {
    FILE *f;
    if (strcmp(path, "-") == 0) return 0;
    f = fopen(path, "wb");
    if (!f || fwrite(data, sizeof(double), count, f) != count) {
        fprintf(stderr, "cannot write %s\n", path);
        if (f) fclose(f);
        return 2;
    }
    fclose(f);
    return 0;
}
#endif

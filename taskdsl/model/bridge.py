"""CasADi functions of a robot model, built with Pinocchio's casadi interface.

Two ways to get them, with the same outputs:

* ``pinocchio.casadi`` (conda-forge builds of Pinocchio have it): built in-process.
* the C++ bridge (``codegen/bridge/pinocchio_bridge.cpp``) otherwise, because the PyPI
  ``pin`` wheels lack that Python module but ship the C++ headers of the casadi autodiff.
  The bridge is compiled once per environment and cached under
  ``${TASKDSL_CACHE:-~/.cache/taskdsl}/bridge-<key>/``; the functions it writes for a robot
  are cached under ``functions-<key>/`` next to it. It runs under a memory limit
  (:data:`BRIDGE_MEMORY_LIMIT`) and a timeout.

Both caches are filled by :func:`taskdsl.resources.build_once`: in a temporary folder renamed
into place (no process sees a half-written entry), with the sha256 of every file recorded and
checked before the executable is run or a function is deserialized (a changed file means a
rebuild, never other kinematics).

The functions (all of q, shape (nq, 1)):

* ``frame_<i>``: Pinocchio frame i's world position p (3x1), rotation world_R_frame (3x3) and
  Jacobian in ``LOCAL_WORLD_ALIGNED`` (6 x nv, rows [linear; angular]);
* ``gravity``: g(q) (nv x 1); ``mass_matrix``: M(q) (nv x nv, symmetric, with armature).
"""

from __future__ import annotations

import hashlib
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import casadi
import pinocchio as pin

from taskdsl.errors import ToolchainError
from taskdsl.model.robot import MAX_JOINTS, MAX_LINKS
from taskdsl.resources import NO_MANIFEST, build_once, cache_dir, codegen_dir, damage, read_verified

# The stubs of pinocchio and casadi do not declare their versions (the cache key and messages need them).
PIN_VERSION: str = getattr(pin, "__version__", "unknown")
CASADI_VERSION: str = getattr(casadi, "__version__", "unknown")

# The flags FACTS.md verified for the pin 4.1 and casadi 3.8 wheels: Pinocchio's headers need
# the larger Boost.MPL/Fusion limits; the build is dominated by
# the C++ front end (about 2 min on this kind of machine; -O0 is no faster).
CXX = "g++"
CXXFLAGS = (
    "-std=c++17",
    "-O1",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
    # Pinocchio 4's serialization header drags in deprecated constraint types: not ours.
    "-Wno-deprecated-declarations",
)
LIBS = ("-lpinocchio_default", "-lboost_serialization", "-lcasadi")

BRIDGE_SOURCE = "pinocchio_bridge.cpp"
BRIDGE_EXE = "pinocchio_bridge"
# Bump when the set or layout of saved functions changes. 2: entries carry a digest list
# (entries of format 1 had none and are never used).
_FUNCTIONS_FORMAT = "2"

#: Address space the bridge may use, bytes. A chain of 64 joints (:data:`MAX_JOINTS`) and
#: 256 links (:data:`MAX_LINKS`) peaks at about 120 MB of it; the need grows with the joints
#: cubed (128 joints: 665 MB, 200: 2.3 GB, 500: past 24 GB), so only a model past the limits
#: could reach this.
BRIDGE_MEMORY_LIMIT = 2 * 2**30
#: Seconds the bridge may take for one model (64 joints and 256 links: about 3 s).
BRIDGE_TIMEOUT = 600.0


def has_pinocchio_casadi() -> bool:
    """Whether the installed Pinocchio has the Python module ``pinocchio.casadi``."""
    try:
        import pinocchio.casadi  # noqa: F401
    except ImportError:
        return False
    return True


def robot_functions(model: pin.Model, digest: str) -> dict[str, casadi.Function]:
    """The casadi functions of one model (see the module docstring for names and outputs).

    Args:
        model: numeric Pinocchio model (nq == nv), with its armature set.
        digest: a digest of everything the model was built from (``Robot.digest``); keys the
            on-disk cache of the bridge's output.

    Raises:
        ToolchainError: no C++ compiler, the wheels lack the headers, or the bridge failed.
    """
    if has_pinocchio_casadi():
        return _functions_from_python(model)
    return _functions_from_bridge(model, digest)


# --- pinocchio.casadi (conda builds) ---------------------------------------------------------


def _functions_from_python(model: pin.Model) -> dict[str, casadi.Function]:
    import pinocchio.casadi as cpin

    cmodel = cpin.Model(model)
    cdata = cmodel.createData()
    q = casadi.SX.sym("q", model.nq, 1)
    zero = casadi.SX.zeros(model.nv, 1)
    cpin.computeJointJacobians(cmodel, cdata, q)
    cpin.updateFramePlacements(cmodel, cdata)
    out: dict[str, casadi.Function] = {}
    for i in range(model.nframes):
        jac = cpin.getFrameJacobian(cmodel, cdata, i, pin.LOCAL_WORLD_ALIGNED)
        oMf = cdata.oMf[i]
        out[f"frame_{i}"] = casadi.Function(
            f"frame_{i}", [q], [oMf.translation, oMf.rotation, jac], ["q"], ["p", "R", "J"]
        )
    out["gravity"] = casadi.Function("gravity", [q], [cpin.rnea(cmodel, cdata, q, zero, zero)], ["q"], ["g"])
    mass = cpin.crba(cmodel, cdata, q)
    mass = casadi.triu(mass) + casadi.triu(mass, False).T  # crba fills the upper triangle
    out["mass_matrix"] = casadi.Function("mass_matrix", [q], [mass], ["q"], ["M"])
    return out


# --- the C++ bridge (PyPI wheels) ------------------------------------------------------------


def _wheel_dirs() -> tuple[Path, Path]:
    """(cmeel prefix of the pin wheel, casadi package folder)."""
    casadi_dir = Path(casadi.__file__).resolve().parent
    # pin installs pinocchio under <site>/cmeel.prefix/lib/pythonX.Y/site-packages/.
    prefix = next((p for p in Path(pin.__file__).resolve().parents if p.name == "cmeel.prefix"), None)
    if prefix is None:
        prefix = casadi_dir.parent / "cmeel.prefix"
    return prefix, casadi_dir


def _compile_command(source: Path, exe: Path) -> list[str]:
    prefix, casadi_dir = _wheel_dirs()
    lib = prefix / "lib"
    return [
        CXX,
        *CXXFLAGS,
        f"-I{prefix / 'include'}",
        f"-I{casadi_dir / 'include'}",
        f"-I{casadi_dir / 'include' / 'eigen3'}",
        str(source),
        "-o",
        str(exe),
        f"-L{lib}",
        f"-L{casadi_dir}",
        *LIBS,
        f"-Wl,-rpath,{lib}",
        f"-Wl,-rpath,{casadi_dir}",
    ]


def bridge_key() -> str:
    """Cache key of the bridge executable: its source, the pin and casadi versions, the flags."""
    h = hashlib.sha256()
    h.update((codegen_dir() / "bridge" / BRIDGE_SOURCE).read_bytes())
    for part in (PIN_VERSION, CASADI_VERSION, CXX, *CXXFLAGS, *LIBS):
        h.update(b"\0" + part.encode())
    return h.hexdigest()[:16]


def ensure_bridge() -> Path:
    """Path of the bridge executable, compiling it first if this environment has none yet.

    The cached executable is used only while it matches the sha256 recorded when it was built
    (:func:`taskdsl.resources.build_once`); a damaged one is rebuilt.

    Raises:
        ToolchainError: no ``g++``, the pin wheel lacks the casadi headers, the build failed,
            or the cache folder cannot be written.
    """
    final = cache_dir() / f"bridge-{bridge_key()}"
    problem = damage(final)
    if problem is not None and not (problem == NO_MANIFEST and _looks_like_a_bridge(final)):
        _check_toolchain()  # before anything is written to the cache

    def build(tmp: Path) -> None:
        source = codegen_dir() / "bridge" / BRIDGE_SOURCE
        print(
            "taskdsl: building the Pinocchio-casadi bridge (one time, about 2 minutes)...", file=sys.stderr, flush=True
        )
        start = time.monotonic()
        proc = subprocess.run(_compile_command(source, tmp / BRIDGE_EXE), capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise ToolchainError(
                f"building the Pinocchio-casadi bridge failed ({CXX} exit {proc.returncode}):\n" + _tail(proc.stderr)
            )
        (tmp / "build.log").write_text(
            f"{' '.join(_compile_command(source, Path(BRIDGE_EXE)))}\n"
            f"built in {time.monotonic() - start:.1f} s\n{proc.stderr}"
        )

    build_once(final, build, adopt=_looks_like_a_bridge)
    return final / BRIDGE_EXE


def _check_toolchain() -> None:
    if shutil.which(CXX) is None:
        raise ToolchainError(
            f"taskdsl needs a C++ compiler ({CXX}) to build its Pinocchio-casadi bridge once; "
            "install it, e.g. `apt-get install g++` (Debian/Ubuntu), then run again"
        )
    prefix, casadi_dir = _wheel_dirs()
    header = prefix / "include" / "pinocchio" / "autodiff" / "casadi.hpp"
    if not header.is_file() or not (casadi_dir / "include" / "casadi").is_dir():
        raise ToolchainError(
            f"the installed pin {PIN_VERSION} / casadi {CASADI_VERSION} wheels lack the C++ "
            f"headers the bridge needs (looked for {header}); install the versions taskdsl pins: "
            "pip install 'pin==4.1.0' 'casadi==3.8.2'"
        )


def _looks_like_a_bridge(folder: Path) -> bool:
    """Whether a bridge folder of a taskdsl that recorded no digests can be kept (saves 2 min).

    Its content cannot be verified (nothing was recorded); this only rejects what is plainly
    not a finished build: no build log, or an executable that is empty, not ELF or not
    executable.
    """
    exe = folder / BRIDGE_EXE
    try:
        with open(exe, "rb") as f:
            magic = f.read(4)
    except OSError:
        return False
    return magic == b"\x7fELF" and os.access(exe, os.X_OK) and (folder / "build.log").is_file()


def _limit_memory() -> None:
    # Runs in the child between fork and exec: the bridge's address space (not just its
    # resident memory) is capped, so a model too big for it fails with std::bad_alloc instead
    # of growing until the kernel kills it (or something else) for lack of memory.
    resource.setrlimit(resource.RLIMIT_AS, (BRIDGE_MEMORY_LIMIT, BRIDGE_MEMORY_LIMIT))


def _run_bridge(exe: Path, model: pin.Model, model_bin: Path, out_dir: Path) -> None:
    """Run the bridge on a model, within :data:`BRIDGE_MEMORY_LIMIT` and :data:`BRIDGE_TIMEOUT`."""
    what = f"the Pinocchio-casadi bridge ({exe})"
    try:
        proc = subprocess.run(
            [str(exe), str(model_bin), str(out_dir)],
            capture_output=True,
            text=True,
            check=False,
            timeout=BRIDGE_TIMEOUT,
            preexec_fn=_limit_memory,
        )
    except subprocess.TimeoutExpired:
        raise ToolchainError(
            f"{what} did not finish within {BRIDGE_TIMEOUT:g} s on model '{model.name}' ({model.nq} joints, "
            f"{model.nframes} frames)"
        ) from None
    except OSError as exc:
        raise ToolchainError(
            f"{what} cannot be run ({exc.strerror or exc}); delete {exe.parent} (taskdsl rebuilds it)"
        ) from None
    if proc.returncode == 0:
        return
    limit = f"{BRIDGE_MEMORY_LIMIT / 2**20:.0f} MiB"
    if "bad_alloc" in proc.stderr or proc.returncode == -signal.SIGKILL:
        raise ToolchainError(
            f"{what} ran out of memory (limit {limit} of address space) on model '{model.name}' "
            f"({model.nq} joints, {model.nframes} frames); a model within taskdsl's limits "
            f"({MAX_JOINTS} joints, {MAX_LINKS} links) needs far less: report this"
        )
    status = f"signal {signal.Signals(-proc.returncode).name}" if proc.returncode < 0 else f"exit {proc.returncode}"
    raise ToolchainError(
        f"{what} failed on model '{model.name}' ({status}, memory limit {limit}):\n"
        + (_tail(proc.stderr) or "(no output)")
    )


def _functions_from_bridge(model: pin.Model, digest: str) -> dict[str, casadi.Function]:
    exe = ensure_bridge()
    key = hashlib.sha256(f"{digest}\0{exe.parent.name}\0{_FUNCTIONS_FORMAT}".encode()).hexdigest()[:16]
    final = cache_dir() / f"functions-{key}"

    def build(tmp: Path) -> None:
        model_bin = tmp / "model.bin"
        model.saveToBinary(str(model_bin))
        _run_bridge(exe, model, model_bin, tmp)
        model_bin.unlink()

    build_once(final, build)
    names = [f"frame_{i}" for i in range(model.nframes)] + ["gravity", "mass_matrix"]
    # Deserialized from the very bytes whose digests were checked, never from the paths.
    contents = read_verified(final, [f"{name}.casadi" for name in names])
    functions = {}
    for name in names:
        text = contents[f"{name}.casadi"].decode("ascii", errors="replace")
        try:
            functions[name] = casadi.StringDeserializer(text).unpack()
        except RuntimeError as exc:
            raise ToolchainError(
                f"cannot load {name}.casadi of the build cache entry {final} ({exc}); delete that folder and run again"
            ) from None
        if not isinstance(functions[name], casadi.Function) or functions[name].name() != name:
            raise ToolchainError(
                f"{name}.casadi in the build cache entry {final} holds something else; delete that folder and run again"
            )
    return functions


def _tail(text: str, lines: int = 30) -> str:
    return "\n".join(text.strip().splitlines()[-lines:])

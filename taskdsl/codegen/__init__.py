"""Stage 5: generated C sources, manifest and the compiled library."""

from taskdsl.codegen.build import build_library, compiler, daqp_library, seal_manifest
from taskdsl.codegen.emit import c_prefix, emit_sources, spec_digest

__all__ = ["build_library", "c_prefix", "compiler", "daqp_library", "emit_sources", "seal_manifest", "spec_digest"]

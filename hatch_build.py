"""Build hook: compile ``src/ironcal/csv_native.c`` into ``ironcal/_csv_native.so`` when a wheel is built.

The library is ironcal's compiled CSV parsing and formatting (``ironcal.csv_native``), loaded with ctypes:
it needs a C compiler (``$CC``, else Python's, else ``cc``) and the C library, not Python's headers. Without
a compiler the wheel is built without it, with a warning, and ironcal runs its numpy paths (the same
results, about three times the CPU for large files). ``IRONCAL_BUILD_NATIVE=0`` skips the compilation;
``IRONCAL_BUILD_NATIVE=1`` makes a failed compilation fail the build.

An editable install (``pip install -e .``) compiles the library into ``src/ironcal/`` beside its source (the
package is imported from there), first removing the one an earlier install left, so a skipped or failed
compilation never leaves a library of older source; a wheel carries it as a platform file (tag
``py3-none-<platform>``).
"""

import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

SOURCE = Path("src/ironcal/csv_native.c")
LIBRARY = "_csv_native.so"
# -ffp-contract=off: no fused multiply-adds, each double operation rounded once (what the C file relies on).
FLAGS = ["-O2", "-std=c11", "-fPIC", "-shared", "-Wall", "-Wextra", "-ffp-contract=off"]


def compiler() -> list[str] | None:
    """The C compiler's command: ``$CC``, the one Python was built with, or ``cc``; None when none is found."""
    for candidate in (os.environ.get("CC"), sysconfig.get_config_var("CC"), "cc", "gcc", "clang"):
        if candidate:
            command = shlex.split(candidate)
            if command and shutil.which(command[0]):
                return command
    return None


def compile_library(root: Path, output: Path) -> str | None:
    """Compile the library to ``output``; None on success, else why not."""
    cc = compiler()
    if cc is None:
        return "no C compiler found (set CC)"
    command = [*cc, *FLAGS, "-o", str(output), str(root / SOURCE), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        return f"{shlex.join(command)} failed:\n{result.stderr.strip()}"
    return None


class NativeBuildHook(BuildHookInterface):
    PLUGIN_NAME = "custom"
    _build: Path | None = None

    def finalize(self, version: str, build_data: dict, artifact_path: str) -> None:
        if self._build is not None:  # the wheel holds its copy now
            shutil.rmtree(self._build, ignore_errors=True)

    def initialize(self, version: str, build_data: dict) -> None:
        if self.target_name != "wheel":
            return
        wanted = os.environ.get("IRONCAL_BUILD_NATIVE", "")
        root = Path(self.root)
        in_tree = root / "src" / "ironcal" / LIBRARY
        if version == "editable":
            in_tree.unlink(missing_ok=True)  # never a library of older source left to load
            if wanted == "0":
                return
            failure = compile_library(root, in_tree)
        else:
            if wanted == "0":
                return
            self._build = Path(tempfile.mkdtemp(prefix="ironcal-native-"))
            output = self._build / LIBRARY
            failure = compile_library(root, output)
            if failure is None:
                build_data["force_include"][str(output)] = f"ironcal/{LIBRARY}"
                build_data["pure_python"] = False
                build_data["tag"] = "py3-none-" + sysconfig.get_platform().replace("-", "_").replace(".", "_")
        if failure is not None:
            if wanted == "1":
                raise RuntimeError(
                    f"ironcal: the compiled CSV library was asked for (IRONCAL_BUILD_NATIVE=1): {failure}"
                )
            print(
                f"warning: ironcal is built without its compiled CSV library ({failure}); "
                "it will read and write CSV with numpy (the same results, more CPU)",
                file=sys.stderr,
            )

"""The README's pipelines at smoke size, and a digest of every stage file they write.

``tests/test_reference_pipelines.py`` runs them in-process and compares each file, dataset for
dataset and attribute for attribute, with ``tests/data/reference_pipelines.npz``, which was made
by this module (``python tests/reference_pipelines.py``) before the structural change of issue 12.
Regenerate it only for a change that is meant to change results, and say so in the commit.
"""

import contextlib
import hashlib
import io
import json
import re
import sys
from pathlib import Path

import h5py
import numpy as np

REFERENCE = Path(__file__).parent / "data" / "reference_pipelines.npz"

# Attributes that say when and how a file was made, not what it holds.
VOLATILE_ATTRIBUTES = {"command", "created", "input_sha256", "ppftool_version"}

# Each pipeline is the README's, with `model --modes 12`, `measure --duration 120 --nperseg
# 32768` and short runs so that the whole set takes seconds; every method and option family
# that writes datasets appears at least once.
PIPELINES = [
    ["model", "--modes", "12", "-o", "beam.h5"],
    ["model", "--support-stiffness", "50", "--modes", "12", "-o", "beam_k50.h5"],
    ["measure", "beam.h5", "--duration", "120", "--nperseg", "32768", "--quiet", "-o", "frf.h5"],
    ["identify", "frf.h5", "-o", "id.h5"],
    ["design", "id.h5", "--target", "33", "-o", "d1.h5"],
    ["design", "id.h5", "--target", "33", "--target", "75", "--target", "133", "-o", "d3.h5"],
    ["design", "id.h5", "--target", "33", "--target", "75", "--method", "placement", "-o", "dp.h5"],
    ["design", "id.h5", "--target", "33", "--target", "75", "--method", "optimize", "-o", "do.h5"],
    ["design", "id.h5", "--target", "33", "--plant", "model", "-o", "dm.h5"],
    ["discretize", "d1.h5", "--fs", "2500", "--emit-c", "f1.h", "-o", "z1.h5"],
    ["discretize", "d3.h5", "--fs", "2500", "--sweep-fs", "1000:5000:3", "-o", "z3.h5"],
    ["run", "z1.h5", "--disturbance", "sine:33.2:0.3", "--duration", "4", "-o", "run1.h5"],
    ["run", "z3.h5", "--disturbance", "random:0.3", "--duration", "4", "--seed", "3",
     "-o", "run3.h5"],
    ["run", "z1.h5", "--disturbance", "sine:33.2:0.3", "--duration", "3", "--plant",
     "identified", "-o", "run1_id.h5"],
]  # fmt: skip
TEXT_OUTPUTS = ["f1.h"]


def run_pipelines(folder: Path) -> None:
    """Run every pipeline command in-process with ``folder`` as the working directory."""
    from ppftool.cli import main

    with contextlib.chdir(folder):
        for argv in PIPELINES:
            with contextlib.redirect_stderr(io.StringIO()) as err:
                try:
                    main(argv)
                except SystemExit as stop:
                    if stop.code not in (0, None):
                        raise AssertionError(
                            f"{argv} exited {stop.code}: {err.getvalue()}"
                        ) from None


def _attributes(prefix: str, attrs, out: dict) -> None:
    for key in sorted(attrs):
        if key in VOLATILE_ATTRIBUTES:
            continue
        out[f"{prefix}@{key}"] = _plain(attrs[key])


def _plain(value) -> np.ndarray:
    """An attribute or dataset as an array of numbers or of str (never of objects or bytes)."""
    value = np.asarray(value)
    if value.dtype.kind in "OS":
        value = np.array([v.decode() if isinstance(v, bytes) else str(v) for v in value.flat])
        return value.reshape(()) if value.size == 1 and not value.shape else value
    return value


def digest(path: Path) -> dict:
    """Every dataset and non-volatile attribute of a stage file, keyed by its path."""
    out: dict = {}
    with h5py.File(path, "r") as f:
        _attributes("", f.attrs, out)

        def visit(name, obj):
            _attributes(name, obj.attrs, out)
            if isinstance(obj, h5py.Dataset):
                out[name] = _plain(obj[()])

        f.visititems(visit)
    return out


def digest_folder(folder: Path) -> dict:
    """The digests of every file the pipelines wrote, keyed ``FILE:PATH``."""
    out = {}
    for argv in PIPELINES:
        name = argv[argv.index("-o") + 1]
        out.update({f"{name}:{k}": v for k, v in digest(folder / name).items()})
    for name in TEXT_OUTPUTS:
        # the provenance line names the input's hash, which holds volatile attributes
        lines = (folder / name).read_text().splitlines()
        out[f"{name}:text"] = np.array("\n".join(ln for ln in lines if "sha256" not in ln))
    return out


# The root loci's traces: gains refined where the locus bends, so how many samples a trace has
# turns on the last bits of each eigenvalue solve, which differ between BLAS kernels (AVX2
# against AVX-512). Each step's chosen gain and poles, the design itself, are still compared.
LOCUS_TRACE = re.compile(r"/steps/step\d+/(gains|poles)$")

# The optimiser's result (and its objective values) moves by about 1e-6 between BLAS kernels:
# its iterations amplify the rounding of every objective evaluation.
OPTIMIZED_FILES = ("do.h5:",)


def tolerance(key: str, rtol: float) -> float:
    """The relative tolerance of one digest entry: looser for the optimiser's file."""
    return max(rtol, 1e-5) if key.startswith(OPTIMIZED_FILES) else rtol


def differences(actual: dict, reference: dict, rtol: float = 1e-8) -> list[str]:
    """What differs between two digests: missing or extra entries, shapes, values.

    Floats are compared to ``rtol`` of the dataset's largest magnitude (iterative fits amplify
    rounding differences of a reordered but equivalent computation, and BLAS kernels differ
    between CPUs); everything else exactly. The root loci's traces are left out
    (:data:`LOCUS_TRACE`).
    """
    problems = [f"missing {k}" for k in sorted(set(reference) - set(actual))]
    problems += [f"new {k}" for k in sorted(set(actual) - set(reference))]
    for key in sorted(set(actual) & set(reference)):
        if LOCUS_TRACE.search(key):
            continue
        a, r = np.asarray(actual[key]), np.asarray(reference[key])
        if a.shape != r.shape:
            problems.append(f"{key}: shape {a.shape} != {r.shape}")
        elif r.dtype.kind in "fc":
            scale = float(np.max(np.abs(r[np.isfinite(r)]), initial=0.0))
            if not np.allclose(a, r, rtol=0.0, atol=tolerance(key, rtol) * scale, equal_nan=True):
                worst = float(np.nanmax(np.abs(a - r)))
                problems.append(f"{key}: differs by {worst:.3g} (scale {scale:.3g})")
        elif r.dtype.kind == "U" and key.endswith("@parameters"):
            if json.loads(str(a)) != json.loads(str(r)):
                problems.append(f"{key}: {a} != {r}")
        elif not np.array_equal(a, r):
            problems.append(f"{key}: {a} != {r}")
    return problems


def _key(value: np.ndarray) -> str:
    raw = value.tobytes() + str(value.dtype).encode() + str(value.shape).encode()
    return hashlib.sha256(raw).hexdigest()[:24]


def save_reference(table: dict, path: Path = REFERENCE) -> None:
    """Store a digest with each distinct array once (the files repeat their upstream groups)."""
    index = {k: _key(v) for k, v in table.items()}
    arrays = {index[k]: v for k, v in table.items()}
    np.savez_compressed(path, index=np.array(json.dumps(index)), **arrays)


def load_reference(path: Path = REFERENCE) -> dict:
    """The digest :func:`save_reference` stored."""
    with np.load(path) as stored:
        index = json.loads(str(stored["index"]))
        return {k: stored[h] for k, h in index.items()}


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        run_pipelines(Path(tmp))
        table = digest_folder(Path(tmp))
    REFERENCE.parent.mkdir(exist_ok=True)
    save_reference(table)
    print(
        f"{len(table)} entries -> {REFERENCE} ({REFERENCE.stat().st_size} bytes)", file=sys.stderr
    )

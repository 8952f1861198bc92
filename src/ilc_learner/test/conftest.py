"""The learner tests reuse the engine tests' trial helpers (simulated trials, trial bags)."""
import pathlib
import sys

ENGINE_TESTS = pathlib.Path(__file__).resolve().parents[2] / "ilc_core" / "test"
if str(ENGINE_TESTS) not in sys.path:
    sys.path.insert(0, str(ENGINE_TESTS))

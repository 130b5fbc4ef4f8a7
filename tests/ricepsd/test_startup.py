"""`ricepsd --help` must not pay for the heavy libraries: only the measuring code imports them."""
import subprocess
import sys

HEAVY = ("numba", "cv2", "skimage", "matplotlib", "pandas")


def test_importing_the_cli_loads_no_heavy_library():
    code = ("import sys, ricepsd, ricepsd.cli\n"
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""


def test_help_runs_without_heavy_libraries_and_lazy_attributes_still_work():
    code = ("import sys\n"
            "from ricepsd.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            f"print('LOADED', ' '.join(m for m in {HEAVY!r} if m in sys.modules))\n"
            "import ricepsd\n"
            "print('API', callable(ricepsd.measure_images), callable(ricepsd.characteristic_sizes))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert "measure" in r.stdout
    assert [ln for ln in lines if ln.startswith("LOADED")] == ["LOADED "]
    assert "API True True" in lines

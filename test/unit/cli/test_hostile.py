"""Hostile input through the command line: every case is one line on stderr, the expected exit code, no
traceback, no hang, and nothing written (or, for a failed plan, only the PLAN.json that says why)."""
import json
import os
from pathlib import Path

import pytest

from robust_planner.cli import main
from bagtools import _corrupt, write_bag

ROOT = Path(__file__).resolve().parents[3]
FJ = str(ROOT / "config" / "flexible_joint.yaml")
CRANE_PY = str(ROOT / "test" / "models" / "gantry_crane.py")

BOMB = "\n".join(["l0: &l0 [x, x, x, x, x, x, x, x, x]"] + [
    f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(1, 9)] + [
    "planner_node:", "  ros__parameters:", "    model: flexible_joint", "    joint_names: *l8"])


OSCILLATOR = """import sympy as sp
from robust_planner.models.base import Joint, Model
q = sp.Symbol("{q}", real=True)
v, u, m, k = sp.symbols("v u m k", real=True)
MODEL = Model(name="osc", states=(q, v), state_units=("m", "m/s"), inputs=(u,), input_units=("N",), params=(m, k),
              nominal=({nominal}), param_units=("kg", "N/m"), f=sp.Matrix([v, (-k * q + u) / m]),
              joints=(Joint("mass", "{q}", "v", actuated=True),), effort_input="u", energy={energy})
"""
MODEL_VARIANTS = {
    "numpy_state": {"q": "numpy"}, "spaced_state": {"q": "q 1"}, "keyword_state": {"q": "lambda"},
    "underscore_state": {"q": "_out"}, "text_nominal": {"nominal": "'abc', 1.0"}, "nan_nominal": {"nominal": "float('nan'), 1.0"},
    "zero_energy": {"energy": "0 * q"}, "negative_energy": {"energy": "-(m * v**2 / 2 + k * q**2 / 2)"},
    "indefinite_energy": {"energy": "m * v**2 / 2 - k * q**2 / 2"}, "tilted_energy": {"energy": "m * v**2 / 2 + k * q**2 / 2 + q"},
}


def _oscillator(q="q", nominal="1.0, 1.0", energy="m * v**2 / 2 + k * q**2 / 2 - u * q"):
    return OSCILLATOR.format(q=q, nominal=nominal, energy=energy)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    (d / "latin1.yaml").write_bytes("planner_node:\n  ros__parameters:\n    model: caf\xe9\n".encode("latin-1"))
    (d / "broken.yaml").write_text("planner_node: [\n")
    (d / "list.yaml").write_text("- 1\n- 2\n")
    base = "planner_node:\n  ros__parameters:\n    model: flexible_joint\n"
    (d / "params_text.yaml").write_text(base + "    model_parameters: abc\n")
    (d / "params_list.yaml").write_text(base + "    model_parameters: [1, 2]\n")
    (d / "unknown_key.yaml").write_text(base + "    colour: blue\n")
    (d / "unknown_model.yaml").write_text("planner_node:\n  ros__parameters:\n    model: teapot\n")
    (d / "raises.py").write_text("raise RuntimeError('boom')\n")
    (d / "raises.yaml").write_text("planner_node:\n  ros__parameters:\n    model: raises.py\n")
    (d / "nomodel.py").write_text("X = 1\n")
    (d / "nomodel.yaml").write_text("planner_node:\n  ros__parameters:\n    model: nomodel.py\n")
    (d / "bomb.yaml").write_text(BOMB)
    for name, change in MODEL_VARIANTS.items():  # model files that are not usable data
        (d / f"{name}.py").write_text(_oscillator(**change))
        (d / f"{name}.yaml").write_text(f"planner_node:\n  ros__parameters:\n    model: {name}.py\n"
                                        "    start_positions: [1.0]\n")
    (d / "digits.yaml").write_text(base + "    duration: " + "9" * 5000 + "\n")
    (d / "far_goal.yaml").write_text(base + "    goal_positions: [1.0e+308]\n")
    (d / "tiny_duration.yaml").write_text(base + "    duration: 1.0e-300\n")
    (d / "a_file").write_text("not a folder")
    (d / "existing.txt").write_text("keep me")
    plan = d / "good.json"
    assert main(["plan", FJ, "--duration", "2.0", "--out", str(plan)]) == 0
    good = json.loads(plan.read_text())
    (d / "latin1.json").write_bytes(b'{"format": "caf\xe9"}')
    (d / "notjson.json").write_text("{nope")
    (d / "notplan.json").write_text('{"hello": 1}')
    (d / "params.json").write_text(json.dumps({**good, "parameters": [1, 2]}))
    (d / "long.json").write_text(json.dumps({**good, "duration": 1e6}))
    (d / "nan.json").write_text(json.dumps({**good, "t": [0.0, None]}).replace("null", "NaN"))
    (d / "nobag").mkdir()
    # special files: FIFOs (a reader would block for ever), a socket, and model files that leave at import
    for name in ("fifo.yaml", "fifo.json", "fifo.py", "fifo_out.json"):
        os.mkfifo(d / name)
    (d / "fifo_model.yaml").write_text("planner_node:\n  ros__parameters:\n    model: fifo.py\n")
    import socket

    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(d / "socket.json"))
    sock.close()
    (d / "exits.py").write_text("import sys\nsys.exit(3)\n")
    (d / "exits.yaml").write_text("planner_node:\n  ros__parameters:\n    model: exits.py\n")
    (d / "interrupts.py").write_text("raise KeyboardInterrupt\n")
    (d / "interrupts.yaml").write_text("planner_node:\n  ros__parameters:\n    model: interrupts.py\n")
    write_bag(d / "fifobag", 20)
    os.mkfifo(d / "fifobag" / "fifobag_1.mcap")
    write_bag(d / "bag", 20)
    write_bag(d / "corrupt", 2000, chunk_size=4096)
    _corrupt(d / "corrupt", 3, "zeros")
    write_bag(d / "garbage2", 300, chunk_size=2048)
    (d / "garbage2" / "garbage2_1.mcap").write_bytes(b"not an MCAP file")
    (d / "garbage2" / "metadata.yaml").unlink()  # a killed recorder's folder
    return d


# (argv with {d} for the inputs folder and {o} for an empty output folder, expected exit code, error text)
CASES = [
    # plan: the config file
    (["plan", "{d}/missing.yaml", "--out", "{o}/p.json"], 2, "cannot read config file"),
    (["plan", "{d}/latin1.yaml", "--out", "{o}/p.json"], 2, "not a UTF-8 text file"),
    (["plan", "{d}/broken.yaml", "--out", "{o}/p.json"], 2, "malformed YAML"),
    (["plan", "{d}/list.yaml", "--out", "{o}/p.json"], 2, "expected a mapping"),
    (["plan", "{d}/params_text.yaml", "--out", "{o}/p.json"], 2, "model_parameters must be a mapping"),
    (["plan", "{d}/params_list.yaml", "--out", "{o}/p.json"], 2, "model_parameters must be a mapping"),
    (["plan", "{d}/unknown_key.yaml", "--out", "{o}/p.json"], 2, "unknown key\\(s\\) colour"),
    (["plan", "{d}/unknown_model.yaml", "--out", "{o}/p.json"], 2, "unknown model 'teapot'"),
    (["plan", "{d}/raises.yaml", "--out", "{o}/p.json"], 2, "failed to load: RuntimeError: boom"),
    (["plan", "{d}/nomodel.yaml", "--out", "{o}/p.json"], 2, "does not define MODEL"),
    (["plan", "{d}/bomb.yaml", "--out", "{o}/p.json"], 2, "joint_names must be"),
    # plan: overrides
    (["plan", FJ, "--set", "k=abc", "--out", "{o}/p.json"], 2, "must be comma-separated numbers"),
    (["plan", FJ, "--set", "k=1e308", "--out", "{o}/p.json"], 2, "PARAMETER_CAP"),
    (["plan", FJ, "--set", "J1=1e-300", "--out", "{o}/p.json"], 2, "PARAMETER_CAP"),
    (["plan", FJ, "--set", "k=-1", "--out", "{o}/p.json"], 2, "must be finite and > 0"),
    (["plan", FJ, "--set", "k=nan", "--out", "{o}/p.json"], 2, "must be finite"),
    (["plan", FJ, "--set", "nope=1", "--out", "{o}/p.json"], 2, "has no parameter 'nope'"),
    (["plan", FJ, "--set", "k", "--out", "{o}/p.json"], 2, "--set expects NAME=VALUE"),
    (["plan", FJ, "--duration", "0", "--out", "{o}/p.json"], 2, "must be finite and > 0 s"),
    (["plan", FJ, "--duration", "1e308", "--out", "{o}/p.json"], 2, "MAX_DURATION"),
    (["plan", FJ, "--duration", "nan", "--out", "{o}/p.json"], 2, "must be finite and > 0 s"),
    (["plan", FJ, "--duration", "soon", "--out", "{o}/p.json"], 2, "a number of seconds or 'auto'"),
    (["plan", FJ, "--effort-limit", "-1", "--out", "{o}/p.json"], 2, "must be > 0 or 'none'"),
    (["plan", FJ, "--effort-limit", "lots", "--out", "{o}/p.json"], 2, "comma-separated numbers"),
    (["plan", FJ, "--start", "1,2,3", "--out", "{o}/p.json"], 2, "must have 1 or 2 entries"),
    (["plan", FJ, "--goal", "nan", "--out", "{o}/p.json"], 2, "must be finite"),
    (["plan", FJ, "--goal", "1e400", "--out", "{o}/p.json"], 2, "must be finite"),
    (["plan", FJ, "--robust", "zzz", "--out", "{o}/p.json"], 2, "has no parameter 'zzz'"),
    (["plan", FJ, "--robust", "k@-1", "--out", "{o}/p.json"], 2, "the copy's k must be finite and > 0"),
    (["plan", FJ, "--robust", "k,k", "--out", "{o}/p.json"], 2, "repeat"),
    (["plan", FJ, "--robust", "k#", "--out", "{o}/p.json"], 2, "NAME, NAME\\^2, NAME@VALUE, NAME=LO:HI or exact"),
    (["plan", FJ, "--robust", ",".join(f"k@{v}" for v in (0.6, 0.7, 0.8, 0.9, 1.1, 1.2, 1.3, 1.4, 1.5)) + ",k",
      "--duration", "auto", "--effort-limit", "2.5", "--out", "{o}/p.json"], 2, "MAX_AUGMENTED_STATES"),
    # worst-case terms
    (["plan", FJ, "--robust", "k=nan:1.3", "--effort-limit", "2.5", "--out", "{o}/p.json"], 2, "must be finite"),
    (["plan", FJ, "--robust", "k=0.7:inf", "--effort-limit", "2.5", "--out", "{o}/p.json"], 2, "must be finite"),
    (["plan", FJ, "--robust", "k=1e300:1e301", "--effort-limit", "2.5", "--out", "{o}/p.json"], 2,
     "must have a magnitude within"),
    (["plan", FJ, "--robust", "k=1.3:0.7", "--effort-limit", "2.5", "--out", "{o}/p.json"], 2, "LO < HI"),
    (["plan", FJ, "--robust", "k=0.7:1.3", "--duration", "3", "--out", "{o}/p.json"], 2, "need an effort limit"),
    (["plan", FJ, "--robust", "k=1.1:1.3", "--effort-limit", "2.5", "--duration", "3", "--out", "{o}/p.json"], 2,
     "must contain the planned value"),
    (["plan", FJ, "--robust", "k=0.7:1.3,k^2", "--effort-limit", "2.5", "--out", "{o}/p.json"], 2,
     "cannot be combined"),
    (["plan", FJ, "--robust", "exact", "--effort-limit", "2.5", "--out", "{o}/p.json"], 2, "needs a range term"),
    (["plan", FJ, "--robust", "k=0.7:1.3,exact,exact", "--effort-limit", "2.5", "--out", "{o}/p.json"], 2,
     "repeat"),
    (["plan", FJ, "--robust", "k=0.7:1.3", "--effort-limit", "2.5", "--duration", "auto", "--out", "{o}/p.json"], 2,
     "ask spec mode"),
    (["plan", FJ, "--spec-param", "k", "--spec-range", "0.7:1.3", "--spec-max-energy", "1e-5", "--effort-limit",
      "2.5", "--duration", "-1", "--out", "{o}/p.json"], 2, "duration"),
    (["plan", FJ, "--nu", "0", "--out", "{o}/p.json"], 2, "smoothing_nu must be in \\[1e-12, 1\\], got 0"),
    (["plan", FJ, "--nu", "2", "--out", "{o}/p.json"], 2, "smoothing_nu must be in \\[1e-12, 1\\], got 2"),
    (["plan", FJ, "--sample-period", "1e-8", "--out", "{o}/p.json"], 2, "sample_period must be in \\[1e-05, 1\\] s"),
    # plan: the outputs
    (["plan", FJ, "--out", ""], 2, "an output path is empty"),
    (["plan", FJ, "--out", "{o}/missing/p.json"], 2, "does not exist"),
    (["plan", FJ, "--out", "{o}"], 2, "is a folder, not a file"),
    (["plan", FJ, "--out", "{d}/a_file/p.json"], 2, "is not a folder"),
    (["plan", FJ, "--out", "{o}/p.json", "--csv", "{o}/p.json"], 2, "given for two outputs"),
    (["plan", FJ, "--out", "{o}/p.json", "--csv", "{o}/missing/p.csv"], 2, "does not exist"),
    (["plan", FJ, "--out", "{o}/p.json", "--plot", "{d}/a_file/p.png"], 2, "is not a folder"),
    (["plan", FJ, "--out", "{o}/p.json", "--plot", "{o}"], 2, "is a folder, not a file"),
    # plan: spec mode
    (["plan", FJ, "--spec-param", "k", "--spec-range", "0.7:1.3", "--spec-max-energy", "1e-5", "--effort-limit",
      "2.5", "--duration", "auto", "--spec-grid", "10000000", "--out", "{o}/p.json"], 2, "MAX_SPEC_GRID"),
    (["plan", FJ, "--spec-param", "k", "--spec-range", "0.7", "--spec-max-energy", "1e-5", "--effort-limit",
      "2.5", "--duration", "auto", "--out", "{o}/p.json"], 2, "must be LO:HI"),
    (["plan", FJ, "--spec-param", "k", "--spec-range", "0.7:1.3", "--spec-max-energy", "-1", "--effort-limit",
      "2.5", "--duration", "auto", "--out", "{o}/p.json"], 2, "--spec-max-energy must be finite and > 0"),
    (["plan", FJ, "--spec-param", "k", "--spec-range", "0:1.3", "--spec-max-energy", "1e-5", "--effort-limit",
      "2.5", "--duration", "auto", "--out", "{o}/p.json"], 2, "must be finite and > 0"),
    (["plan", FJ, "--spec-param", "k", "--spec-range", "0.7:1.3", "--spec-max-energy", "1e-5", "--effort-limit",
      "2.5", "--duration", "auto", "--robust", "k", "--out", "{o}/p.json"], 2, "exclude each other"),
    (["plan", FJ, "--spec-param", "k", "--out", "{o}/p.json"], 2, "needs --spec-param, --spec-range"),
    # evaluate
    (["evaluate", "{d}/missing.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "cannot read plan"),
    (["evaluate", "{d}/latin1.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "not UTF-8"),
    (["evaluate", "{d}/notjson.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "invalid JSON"),
    (["evaluate", "{d}/notplan.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "not a robust_planner plan"),
    (["evaluate", "{d}/params.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "malformed plan file"),
    (["evaluate", "{d}/long.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "beyond the caps"),
    (["evaluate", "{d}/nan.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "non-finite|inconsistent shapes|malformed plan file"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "0.7:1.3:10000000", "--out", "{o}/e.json"], 2,
     "MAX_RANGE_POINTS"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "1e308:1e308:2", "--out", "{o}/e.json"], 2,
     "PARAMETER_CAP"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "-1:1:3", "--out", "{o}/e.json"], 2,
     "must be finite and > 0"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "abc", "--out", "{o}/e.json"], 2, "LO:HI:N"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "0.7:1.3:1", "--out", "{o}/e.json"], 2,
     "one point for two different ends: N must be >= 2"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "1.3:0.7:5", "--out", "{o}/e.json"], 2,
     r"must have LO <= HI, got '1.3:0.7:5' \(write 0.7:1.3:5\)"),
    (["compare", FJ, "--param", "k", "--range", "0.7:1.3:1", "--out", "{o}/cmp"], 2, "N must be >= 2"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "0.7:1.3:3", "--settle", "1e308", "--out",
      "{o}/e.json"], 2, "MAX_SETTLE"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "0.7:1.3:3", "--settle", "0", "--out",
      "{o}/e.json"], 2, "--settle must be in"),
    (["evaluate", "{d}/good.json", "--param", "nope", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "has no parameter 'nope'"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json", "--plot",
      "{o}/missing/e.png"], 2, "does not exist"),
    (["evaluate", "{d}/good.json", "--model", CRANE_PY, "--param", "k", "--range", "0.7:1.3:3", "--out",
      "{o}/e.json"], 2, "but --model .* defines 'gantry_crane'"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json", "--plot",
      "{o}/e.json"], 2, "given for two outputs"),
    # compare
    (["compare", FJ, "--param", "k", "--range", "0.7:1.3:3", "--out", "{d}/a_file/cmp"], 2, "is not a folder"),
    (["compare", FJ, "--param", "k", "--range", "0:1.3:3", "--out", "{o}/cmp"], 2, "must be finite and > 0"),
    (["compare", FJ, "--param", "k", "--range", "0.7:1.3:3", "--settle", "-1", "--out", "{o}/cmp"], 2,
     "--settle must be in"),
    (["compare", FJ, "--param", "k", "--range", "0.7:1.3:3", "--out", "{d}/existing.txt"], 2,
     "exists and is not a folder"),
    # report, bag
    (["report", "{d}/bag", "--out", "{d}/existing.txt"], 2, "exists and is not a folder"),
    (["report", "{d}/missing_bag"], 2, "missing_bag"),
    (["bag", "info", "{d}/missing_bag"], 2, "missing_bag"),
    (["bag", "info", "{d}/nobag"], 2, "nobag"),
    (["bag", "info", "{d}/corrupt"], 2, r"corrupt_0.mcap: chunk 3 at byte \d+ is corrupt"),
    (["report", "{d}/corrupt"], 2, r"chunk 3 at byte \d+ is corrupt .*bag recover"),
    (["replay", "{d}/corrupt"], 2, r"chunk 3 at byte \d+ is corrupt"),
    (["bag", "recover", "{d}/garbage2", "--out", "{o}/r"], 2, r"garbage2_1.mcap: not an MCAP file .*nothing was written"),
    (["bag", "recover", "{d}/garbage2", "--in-place"], 2, r"not an MCAP file .*nothing was written"),
    (["bag", "recover", "{d}/bag", "--out", "{d}/existing.txt"], 2, "already exists"),
    (["bag", "recover", "{d}/bag", "--out", "{d}/a_file/x"], 2, "is not a folder"),
    (["bag", "recover", "{d}/bag", "--out", "{o}/x", "--in-place"], 2, "not both"),
    (["bag", "info", "{d}/bag", "--out", "{o}/x"], 2, "options of `bag recover`"),
    # nonsense values that every plan would fail on
    (["plan", "{d}/digits.yaml", "--out", "{o}/p.json"], 2, "digits.yaml: a value in it cannot be read"),
    (["plan", "{d}/far_goal.yaml", "--out", "{o}/p.json"], 2, r"goal_positions must be within \+-1e\+06"),
    (["plan", "{d}/tiny_duration.yaml", "--out", "{o}/p.json"], 2, "duration must be at least one sample_period"),
    (["plan", FJ, "--goal", "1e308", "--out", "{o}/p.json"], 2, "must be within"),
    # model files: names, nominal values and the energy checked as data
    (["plan", "{d}/numpy_state.yaml", "--out", "{o}/p.json"], 2, "state name 'numpy' cannot be used \\(the generated code"),
    (["plan", "{d}/spaced_state.yaml", "--out", "{o}/p.json"], 2, "state name 'q 1' cannot be used \\(not a Python identifier"),
    (["plan", "{d}/keyword_state.yaml", "--out", "{o}/p.json"], 2, "state name 'lambda' cannot be used \\(a Python keyword"),
    (["plan", "{d}/underscore_state.yaml", "--out", "{o}/p.json"], 2, "state name '_out' cannot be used"),
    (["plan", "{d}/text_nominal.yaml", "--out", "{o}/p.json"], 2, "the nominal value of m must be a finite number, got 'abc'"),
    (["plan", "{d}/nan_nominal.yaml", "--out", "{o}/p.json"], 2, "the nominal value of m must be a finite number"),
    (["plan", "{d}/zero_energy.yaml", "--out", "{o}/p.json"], 2, "cannot be judged by its energy: .*does not grow away"),
    (["plan", "{d}/negative_energy.yaml", "--out", "{o}/p.json"], 2, "cannot be judged by its energy: .*falls below"),
    (["plan", "{d}/indefinite_energy.yaml", "--out", "{o}/p.json"], 2, "falls below its value at the goal"),
    (["plan", "{d}/tilted_energy.yaml", "--out", "{o}/p.json"], 2, "not at a minimum at the goal"),
    (["compare", "{d}/zero_energy.yaml", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/cmp"], 2,
     "cannot be judged by its energy"),
    # demo: its arguments are checked before any node starts
    (["demo", "--true-k", "nan", "--bag", "none"], 2, "--true-k must be finite and > 0"),
    (["demo", "--true-k", "-1", "--bag", "none"], 2, "--true-k must be finite and > 0"),
    (["demo", "--settle", "0", "--bag", "none"], 2, r"--settle must be in \[0.01, 600\] s"),
    (["demo", "--settle", "inf", "--bag", "none"], 2, r"--settle must be in"),
    (["demo", "--bag", "{d}/a_file/x"], 2, "does not exist|is not a folder"),
    # special files: read only from regular files, never replace a device, FIFO or socket
    (["plan", "{d}/fifo.yaml", "--out", "{o}/p.json"], 2, r"fifo.yaml: config file must be a regular file, but "
                                                          r"this is a FIFO"),
    (["plan", "/dev/zero", "--out", "{o}/p.json"], 2, "/dev/zero: config file must be a regular file, but this "
                                                      "is a character device"),
    (["plan", "{d}", "--out", "{o}/p.json"], 2, "config file must be a regular file, but this is a folder"),
    (["plan", "{d}/fifo_model.yaml", "--out", "{o}/p.json"], 2, "fifo.py: a model file must be a regular file"),
    (["plan", "{d}/exits.yaml", "--out", "{o}/p.json"], 2, r"exits.py failed to load: it called sys.exit\(3\)"),
    (["plan", "{d}/interrupts.yaml", "--out", "{o}/p.json"], 2, "interrupts.py failed to load: it raised "
                                                                "KeyboardInterrupt at import"),
    (["evaluate", "{d}/fifo.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "fifo.json: plan must be a regular file, but this is a FIFO"),
    (["evaluate", "{d}/socket.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "this is a socket"),
    (["evaluate", "/dev/zero", "--param", "k", "--range", "0.7:1.3:3", "--out", "{o}/e.json"], 2,
     "character device"),
    (["plan", FJ, "--out", "{d}/fifo_out.json"], 2, "fifo_out.json: exists and is a FIFO .* refusing to replace"),
    (["plan", FJ, "--out", "{o}/p.json", "--csv", "/dev/null"], 2, "/dev/null: exists and is a character device"),
    (["plan", FJ, "--out", "{d}/socket.json"], 2, "exists and is a socket"),
    (["evaluate", "{d}/good.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "/dev/full"], 2,
     "/dev/full: exists and is a character device"),
    (["bag", "info", "{d}/fifobag"], 2, "fifobag_1.mcap: a bag file must be a regular file, but this is a FIFO"),
    (["report", "{d}/fifobag"], 2, "fifobag_1.mcap: a bag file must be a regular file"),
    (["replay", "{d}/fifobag"], 2, "fifobag_1.mcap: a bag file must be a regular file"),
    (["bag", "recover", "{d}/fifobag", "--out", "{o}/r"], 2, "fifobag_1.mcap: a bag file must be a regular file"),
    (["bag", "info", "/dev/zero"], 2, "a bag file must be a regular file, but this is a character device"),
    # replay, call: refused before any ROS work
    (["replay", "{d}/bag", "--start-offset", "1e308"], 2, "--start-offset must be in"),
    (["replay", "{d}/bag", "--rate", "1e-300"], 2, "--rate must be in"),
    (["replay", "{d}/bag", "--clock", "1e9"], 2, "--clock must be in"),
    (["replay", "{d}/bag", "--remap", "/joint_states:=bad name!"], 2, "not a valid ROS topic name"),
    (["replay", "{d}/bag", "--remap", "/joint_states:=/clock"], 2, "would be published on /clock, which already carries"),
    (["replay", "{d}/bag", "--topics", "/joint_states", "--remap", "/joint_states:=/clock", "--clock"], 2,
     "--clock publishes /clock, which --remap gives to /joint_states"),
    (["replay", "{d}/bag", "--wait-for", "/nope"], 2, "not a topic this replay publishes"),
    (["replay", "{d}/bag", "--wait-for", "/joint_states=0"], 2, r"N must be an integer in \[1, 1000\]"),
    (["replay", "{d}/bag", "--wait-for", "/joint_states=x"], 2, r"N must be an integer"),
    (["replay", "{d}/bag", "--ack-timeout", "nan"], 2, "--ack-timeout must be in"),
    (["replay", "{d}/bag", "--wait-timeout", "1e9"], 2, "--wait-timeout must be in"),
    (["replay", "{d}/bag", "--delay", "-1"], 2, "--delay must be in"),
    (["call", "plan", "--set", "x={a: 1}"], 2, "'x': not a planner_node parameter"),
    (["call", "plan", "--set", "effort_limit={a: 1}"], 2, "effort_limit expects a number"),
    (["call", "plan", "--set", "queue_depth=1.5"], 2, "queue_depth expects an integer"),
    (["call", "plan", "--set", "publish_effort=maybe"], 2, "publish_effort expects true or false"),
    (["call", "plan", "--timeout", "inf"], 2, "--timeout must be in"),
    (["call", "plan", "--timeout", "-1"], 2, "--timeout must be in"),
]


def _files(folder: Path) -> set:
    return {p.relative_to(folder) for p in folder.rglob("*")}


@pytest.mark.parametrize("argv, code, match", CASES, ids=[f"{i:02d}-{c[0][0]}" for i, c in enumerate(CASES)])
def test_hostile_input_is_one_line_and_writes_nothing(inputs, tmp_path, capsys, argv, code, match):
    out = tmp_path / "out"
    out.mkdir()
    before_inputs = _files(inputs)
    args = [a.replace("{d}", str(inputs)).replace("{o}", str(out)) for a in argv]
    rc = main(args)
    captured = capsys.readouterr()
    err = captured.err
    assert rc == code, (rc, err, captured.out)
    assert err.count("\n") == 1 and err.startswith("robust-planner: error:"), err
    assert "Traceback" not in err and len(err) <= len("robust-planner: error: ") + 400 + 1, err  # MAX_MESSAGE
    assert __import__("re").search(match, err), err
    assert _files(out) == set(), "something was written"
    assert _files(inputs) == before_inputs, "an input folder changed"


def test_the_table_is_large_enough():
    assert len(CASES) >= 60


def test_a_device_named_as_an_output_is_left_as_it_was(tmp_path):
    before = os.stat("/dev/null")
    assert main(["plan", FJ, "--out", str(tmp_path / "p.json"), "--csv", "/dev/null"]) == 2
    after = os.stat("/dev/null")
    assert __import__("stat").S_ISCHR(after.st_mode) and (after.st_ino, after.st_rdev) == (before.st_ino, before.st_rdev)
    assert not (tmp_path / "p.json").exists()


def test_an_infeasible_limit_is_a_failed_plan_said_in_its_json(tmp_path, capsys):
    rc = main(["plan", FJ, "--effort-limit", "1e-9", "--duration", "auto", "--out", str(tmp_path / "p.json"),
               "--csv", str(tmp_path / "p.csv")])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "plan failed" in err, err
    data = json.loads((tmp_path / "p.json").read_text())
    assert data["success"] is False and "effort limit" in data["message"]
    assert not (tmp_path / "p.csv").exists()


def test_outputs_keep_an_existing_mode_and_respect_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        assert main(["plan", FJ, "--duration", "2.0", "--out", str(tmp_path / "new.json")]) == 0
        kept = tmp_path / "kept.json"
        kept.write_text("{}")
        kept.chmod(0o644)
        assert main(["plan", FJ, "--duration", "2.0", "--out", str(kept)]) == 0
    finally:
        os.umask(old)
    assert (tmp_path / "new.json").stat().st_mode & 0o777 == 0o640
    assert kept.stat().st_mode & 0o777 == 0o644


def test_compare_whose_plans_cannot_be_made_exits_1_and_writes_nothing(tmp_path, capsys):
    """A valid request that no plan meets is a failure (1), not bad input (2), as for plan."""
    rc = main(["compare", FJ, "--param", "k", "--range", "0.7:1.3:3", "--effort-limit", "1e-6", "--duration", "none",
               "--out", str(tmp_path / "cmp")])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and err.startswith("robust-planner: failed: no plan meets effort limit")
    assert not (tmp_path / "cmp").exists()

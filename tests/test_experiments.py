"""The experiment scripts: each declares the thesis' figures it reproduces, and the declaration is
the one its scenario gives (Fig. 8.N numbering of the flight's first figure, one number per figure)."""

import ast
from pathlib import Path

import pytest

from mjquad import load_scenario

ROOT = Path(__file__).resolve().parents[1]
#: The thesis' flights (train_hover.py trains and compares a learned policy: no thesis figure).
SCRIPTS = sorted(p for p in (ROOT / "experiments").glob("*.py") if p.name not in ("_common.py", "demo_gif.py", "train_hover.py"))
#: Figures of the thesis per flight: a one-vehicle flight's four (xy path, x(t), y(t), angles); the
#: formation's eleven (x, y and 3-D for each of three vehicles, the angles, the formation).
FIGURES_PER_FLIGHT = {"formation": 11}


def _declared(path: Path) -> tuple[str, str, range]:
    call = next(n for n in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
                if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "main")
    _, scenario, controller = (a.value for a in call.args[:3])
    fig = next(k.value for k in call.keywords if k.arg == "figures")
    return scenario, controller, range(*(a.value for a in fig.args))


def test_there_are_the_four_flights():
    assert [p.stem for p in SCRIPTS] == ["formation", "obstacle_avoidance", "square_mpc", "square_pd"]


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: p.stem)
def test_each_script_declares_the_figures_its_scenario_numbers(path):
    scenario, controller, figures = _declared(path)
    assert load_scenario(scenario).first_thesis_figure(controller) == figures[0]
    assert len(figures) == FIGURES_PER_FLIGHT.get(scenario, 4)
    assert f"Figs 8.{figures[0]}–8.{figures[-1]}" in path.read_text(encoding="utf-8").splitlines()[0]  # and its docstring says so

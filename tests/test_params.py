"""mimic.params: one table behind MotionModel's keywords, the CLI's options and the model file."""
import inspect

import pytest

from mimic import MimicError, MotionModel
from mimic.params import PARAMS, defaults, validate


def test_every_default_passes_its_own_rule():
    assert validate(defaults()) == defaults()


@pytest.mark.parametrize("name", list(PARAMS))
def test_every_parameter_refuses_non_numbers_and_non_finite_values(name):
    p = PARAMS[name]
    for bad in (float("nan"), float("inf"), -float("inf"), True, "fast", [1]):
        with pytest.raises(MimicError, match=f"^{name} must be"):
            p.check(bad)
    with pytest.raises(MimicError, match=f"^{p.option} must be"):
        p.check("fast", p.option)
    if p.low is not None:
        with pytest.raises(MimicError):
            p.check(p.low - 1)
    if p.high is not None:
        with pytest.raises(MimicError):
            p.check(p.high + 1)


def test_rules_in_words_and_normalisation():
    assert PARAMS["energy"].rule() == "a number in (0, 1]"
    assert PARAMS["medoids"].rule() == "a whole number >= 2 or 'auto'"
    assert PARAMS["medoids"].check(" AUTO ") == "auto" and PARAMS["medoids"].check("12") == 12
    assert PARAMS["theta"].check("0.25") == 0.25 and PARAMS["energy"].check(1) == 1.0
    with pytest.raises(MimicError, match="whole number"):
        PARAMS["min_cluster_size"].check(2.5)
    with pytest.raises(MimicError, match=r"\(0, 1\], got 0"):
        PARAMS["energy"].check(0)
    assert PARAMS["pdf_weight"].check(None) is None
    with pytest.raises(MimicError, match="unknown parameter 'alhpa'"):
        validate({"alhpa": 0.3})


def test_motion_model_keywords_are_the_table():
    sig = inspect.signature(MotionModel)
    assert list(sig.parameters) == list(PARAMS)
    assert all(sig.parameters[n].default == p.default for n, p in PARAMS.items())
    m = MotionModel(alpha=0.3, medoids="40")
    assert m.get_params() == {**defaults(), "alpha": 0.3, "medoids": 40}
    with pytest.raises(MimicError, match="^energy must be"):
        MotionModel(energy=1.5)
    with pytest.raises(MimicError, match="unknown parameter"):
        MotionModel(energyy=0.9)


def test_every_fit_parameter_is_a_cli_option_with_the_tables_default_and_help():
    import typer.main

    from mimic.cli import app

    cmd = typer.main.get_command(app).commands["fit"]
    opts = {o: p for p in cmd.params for o in getattr(p, "opts", [])}
    for p in PARAMS.values():
        assert p.option in opts, f"PARAMS[{p.name!r}] has no 'mimic fit' option"
        o = opts[p.option]
        assert o.name == p.name
        assert o.default is None                # not given: --config's value or the table's default applies
        shown = False if p.default is None else p.default if isinstance(p.default, str) else f"{p.default:g}"
        assert o.show_default == shown, p.name
        assert o.help == p.help

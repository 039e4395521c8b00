"""The run specification: strict types, ranges, unknown keys, TOML round trip, one wording."""
import math

import pytest

from adhesion_common.errors import ParameterError
from adhesion_common.spec import (COMMON, DISCRETE_METHODS, OPTIONS, RunSpec, check_bead_number,
                                  options_of, parse_continuation)


def _toml(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, words", [
    ("n = 92.7\ncs = 150\ncb = 2\n", ("N", "integer", "92.7")),
    ("n = 92\ncs = true\ncb = 2\n", ("Cs", "number", "True")),
    ("n = true\ncs = 150\ncb = 2\n", ("N", "integer")),
    ('n = 92\ncs = "150"\ncb = 2\n', ("Cs", "number")),
    ("n = 92\ncs = 150\ncb = 2\nmax_iterations = 10.0\n", ("max_iterations", "integer")),
    ("n = 92\ncs = 150\ncb = 2\nmethod = 3\n", ("method",)),
    ("n = 92\ncs = 150\ncb = 2\ncbb = 3\n", ("cbb", "allowed keys")),
    ("n = 100\ncs = 150\ncb = 2\n", ("N", "10*3^k+2", "92, 272")),
    ("n = 92\ncs = 150\ncb = -2\n", ("Cb", "> 0")),
    ("n = 92\ncs = 150\ncb = nan\n", ("Cb", "> 0")),
    ("n = 92\ncs = 150\n", ("--cb", "required")),
    ('n = 92\ncs = 150\ncb = 2\nprotocol = "fast"\n', ("protocol", "pole-balanced")),
])
def test_toml_values_are_strictly_typed(tmp_path, text, words):
    with pytest.raises(ParameterError) as exc:
        RunSpec.from_toml("discrete", _toml(tmp_path, text))
    msg = str(exc.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg


def test_integer_is_a_float_but_bool_is_not():
    s = RunSpec.make("discrete", N=92, Cs=150, Cb=2)
    assert isinstance(s.Cs, float) and s.Cs == 150.0
    with pytest.raises(ParameterError, match="Cb"):
        RunSpec.make("discrete", N=92, Cs=150, Cb=False)


def test_defaults_and_frozen():
    s = RunSpec.make("discrete", Cs=150, Cb=2)
    for o in options_of("discrete"):
        if not o.required:
            assert s.get(o.name) == o.default
    with pytest.raises(Exception):
        s.N = 92
    with pytest.raises(AttributeError):
        s.no_such_option


@pytest.mark.parametrize("model", ["discrete", "fem"])
def test_to_toml_reproduces_the_spec(tmp_path, model):
    kw = dict(N=272, Cs=150.0, Cb=2.5, L0=0.1)
    if model == "discrete":
        kw.update(method="cg", gtol=1e-6, protocol="true-minimum", init="some/final.vtu")
    else:
        kw.update(bending="classical", n_el=60, branch="buckled", arclength=True, eps=1.5)
    s = RunSpec.make(model, kw)
    p = _toml(tmp_path, s.to_toml(header="reproduce me"))
    assert RunSpec.from_toml(model, p) == s


def test_keys_are_case_insensitive_and_flags_override(tmp_path):
    p = _toml(tmp_path, "N = 92\nCs = 150\nCb = 2\ngtol = 1e-6\n")
    s = RunSpec.from_toml("discrete", p, overrides={"gtol": 1e-5})
    assert s.N == 92 and s.gtol == 1e-5


def test_cli_text_and_toml_values_get_the_same_words():
    n = COMMON[0]
    with pytest.raises(ParameterError) as a:
        n.parse("92.7")
    with pytest.raises(ParameterError) as b:
        n.validate(92.7)
    with pytest.raises(ParameterError) as c:
        check_bead_number(100)
    head = lambda e: str(e.value).split(", got")[0]
    assert head(a) == head(b) == head(c)


def test_discrete_refuses_another_wall_depth():
    with pytest.raises(ParameterError, match="eps"):
        RunSpec.make("discrete", Cs=150, Cb=2, eps=2.0)
    assert RunSpec.make("fem", Cs=150, Cb=2, eps=2.0).eps == 2.0


def test_method_names_are_the_registered_minimizers():
    from discrete.minimize import METHODS

    assert set(DISCRETE_METHODS) == set(METHODS)


def test_rest_sites_are_the_discrete_ones():
    from discrete.sites import REST_SITES

    rest_on = next(o for o in OPTIONS["discrete"] if o.name == "rest_on")
    assert rest_on.choices == tuple(REST_SITES)


def test_fem_option_names_match_the_solver():
    from fem_shell.energy import BENDING_MODELS

    bending = next(o for o in OPTIONS["fem"] if o.name == "bending")
    assert set(bending.choices) == set(BENDING_MODELS)


@pytest.mark.parametrize("text", ["", "cb:50", "kappa:1:2", "cb:1:1", "cb:x:2", "cb:-1:2"])
def test_continuation_text(text):
    with pytest.raises(ParameterError):
        parse_continuation(text)


def test_replace_validates_again():
    s = RunSpec.make("fem", Cs=150, Cb=2)
    assert s.replace(Cb=3).Cb == 3.0
    with pytest.raises(ParameterError, match="Cb"):
        s.replace(Cb=-math.inf)

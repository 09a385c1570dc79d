"""Controller declarations (veloce_mj.control.layout) and the guide's example
(docs/controllers.md)."""

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import veloce_mj_controllers  # noqa: F401
from veloce_mj.control import nominal_dynamics as nd  # the law below reads it as a global
from veloce_mj.control.controller import ControlContext, Controller, register
from veloce_mj.control.layout import Field, Layout, scalar, vector
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate
from veloce_mj.errors import ControllerDefinitionError
from veloce_mj.trajectory import Trajectory

ROOT = Path(__file__).resolve().parent.parent


def law_reading_gain(k, t, q, q_dot, tau, p, s, tab, sig):
    for j in range(4):
        tau[j] = p.gain[j]


def law_reading_nothing(k, t, q, q_dot, tau, p, s, tab, sig):
    pass


@pytest.mark.parametrize(
    "layout, law, match",
    [
        (Layout(signals=(Field("x", ()),)), None, r"'bad': signals field 'x': needs a shape"),
        (Layout(signals=(Field("x", (2, 2)),)), None, r"signals field 'x': signals are 1-D"),
        (
            Layout(params=(vector("x"),), state=(vector("x"),)),
            None,
            r"state field 'x': name already used in params",
        ),
        (Layout(state=(vector("x"), vector("x"))), None, r"state field 'x': name already used"),
        (Layout(params=(Field("x", (4,), dtype="int"),)), None, r"params field 'x': dtype"),
        (Layout(params=(Field("x", (-1,)),)), None, r"params field 'x': bad size -1"),
        (
            Layout(params=(vector("kp"),)),
            law_reading_gain,
            r"'bad': law reads p.gain, but params declares no field 'gain'",
        ),
    ],
)
def test_inconsistent_declarations_are_refused_at_registration(layout, law, match):
    cls = type(
        "Bad", (Controller,), {"layout": layout, "law": staticmethod(law or law_reading_nothing)}
    )
    with pytest.raises(ControllerDefinitionError, match=match):
        register("bad")(cls)


def test_a_class_without_law_is_refused():
    with pytest.raises(ControllerDefinitionError, match="'nolaw': defines no law"):
        register("nolaw")(type("NoLaw", (Controller,), {}))


def _context(n=3, dt=1e-3):
    z = np.zeros((n, 4))
    return ControlContext(trajectory=Trajectory(np.arange(n) * dt, z, z, z, z, z, z, z, 1.0), dt=dt)


class Sized(Controller):
    layout = Layout(
        params=(Field("a", ("m",), "1", "complex"), scalar("c", "s")),
        state=(Field("x", (2, "m"), dtype="complex"),),
        table=(vector("row", "rad", 3),),
        signals=(vector("out", "N m"), vector("extra", "1", 2)),
    )

    def __init__(self, values):
        self.values = values

    def setup(self, context):
        return self.values

    @staticmethod
    def law(k, t, q, q_dot, tau, p, s, tab, sig):
        pass


def test_build_resolves_named_sizes_and_lays_signals_out_contiguously():
    c = Sized({"a": [1j, 2.0, 3.0], "c": 0.5, "row": np.ones((3, 3))})
    c.reset(_context())
    assert c.p.a.shape == (3,) and c.p.a.dtype == np.complex128
    assert c.s.x.shape == (2, 3) and c.tab.row.shape == (3, 3)
    assert c.p.c[0] == 0.5 and not c.p.a.flags.writeable
    assert c.signal_buffer.shape == (6,)
    c.sig.extra[:] = [7.0, 8.0]
    np.testing.assert_array_equal(c.signal_buffer, [0, 0, 0, 0, 7, 8])
    assert list(c.signals()) == ["out", "extra"]
    c0 = Sized({"m": 0, "c": 1.0, "row": 0.0})
    c0.reset(_context())
    assert c0.s.x.shape == (2, 0)


@pytest.mark.parametrize(
    "values, match",
    [
        ({"c": 1.0}, r"size 'm' of field 'a' is not given"),
        ({"m": 2, "c": [1.0, 2.0]}, r"params field 'c' has shape \(1,\), got a value of shape"),
        ({"m": 2, "nope": 3}, r"setup gave nope, which its layout does not declare"),
        ({"m": 2, "row": np.ones((3, 4))}, r"table field 'row' has shape \(3, 3\)"),
        ({"m": 2, "c": 1.0}, r"'Sized': table field 'row' has no value: its setup must return"),
    ],
)
def test_bad_setup_values_are_refused(values, match):
    with pytest.raises(ControllerDefinitionError, match=match):
        Sized(values).reset(_context())


GUIDE = ROOT / "docs" / "controllers.md"
EXAMPLE = ROOT / "examples" / "plain_pd.py"


@pytest.mark.parametrize("example", ["plain_pd.py", "plain_pd.toml"])
def test_guide_shows_the_example_file_verbatim(example):
    text = GUIDE.read_text()
    lang = {"py": "python", "toml": "toml"}[example.rsplit(".", 1)[1]]
    pattern = rf"<!-- example: examples/{re.escape(example)} -->\n```{lang}\n(.*?)```"
    block = re.search(pattern, text, re.S)
    assert block and block.group(1) == (ROOT / "examples" / example).read_text()


def _cli(args, env_extra, cwd):
    env = {**os.environ, **env_extra}
    return subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_guide_example_runs_compiled_from_a_plugin_file(tmp_path):
    """VELOCE_PLUGINS=examples/plain_pd.py: the guide's PD runs through the CLI, compiled, and
    equals PD-FF without feed-forward bit for bit (the same arithmetic)."""
    scen = ROOT / "examples" / "plain_pd.toml"  # the guide's scenario (1 s, kp 600, kd 4)
    out = _cli(
        ["run", str(scen), "--out", str(tmp_path / "run"), "--no-plots", "--no-mcap"],
        {"VELOCE_PLUGINS": str(EXAMPLE)},
        tmp_path,
    )
    assert out.returncode == 0, out.stderr
    res = np.load(tmp_path / "run" / "results.npz")
    ref = simulate(
        sc.load(ROOT / "scenarios/pd_ff.toml").with_overrides(
            {"duration": 1.0, "controller.params.feedforward": False}
        )
    )
    np.testing.assert_array_equal(res["torque"], ref.torque)


def test_an_inconsistent_plugin_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad_ctl.py"
    bad.write_text(
        textwrap.dedent("""
        from veloce_mj.control.controller import Controller, register
        from veloce_mj.control.layout import Layout, vector

        @register("bad_ctl")
        class Bad(Controller):
            layout = Layout(signals=(vector("tau_pd", "N m"), vector("tau_pd", "N m")))
            @staticmethod
            def law(k, t, q, q_dot, tau, p, s, tab, sig):
                pass
    """)
    )
    out = _cli(
        ["run", str(ROOT / "scenarios/pd_ff.toml"), "--out", str(tmp_path / "r")],
        {"VELOCE_PLUGINS": str(bad)},
        tmp_path,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad_ctl" in lines[0] and "'tau_pd'" in lines[0], out.stderr
    missing = _cli(
        ["run", str(ROOT / "scenarios/pd_ff.toml")],
        {"VELOCE_PLUGINS": str(tmp_path / "nope.py")},
        tmp_path,
    )
    assert missing.returncode == 2 and "nope.py" in missing.stderr


def unmarked_helper(x):
    return 2.0 * x


def _ten_ms_scenario():
    """10 ms of the Appendix 6 path: enough to compile and run a law once."""
    return sc.validate(
        {
            "name": "t",
            "controller": {"name": "pd_ff"},
            "trajectory": {"name": "appendix6"},
            "duration": 0.01,
        }
    )


def test_a_law_numba_cannot_compile_is_one_clear_error():
    """A law calling a helper not marked @kernel: compiled, it is refused in one line with
    numba's reason and the hint; interpreted, it runs."""
    if not __import__("veloce_mj.jit", fromlist=["x"]).HAVE_NUMBA:
        pytest.skip("numba disabled (VELOCE_NO_NUMBA)")

    class Listy(Controller):
        name = "listy"

        @staticmethod
        def law(k, t, q, q_dot, tau, p, s, tab, sig):
            for j in range(4):
                tau[j] = -unmarked_helper(q[j])

    s = _ten_ms_scenario()
    with pytest.raises(
        ControllerDefinitionError,
        match=r"'listy': its law does not compile.*unmarked_helper.*@veloce_mj",
    ):
        simulate(s, controller=Listy())
    interpreted = simulate(s.with_overrides({"simulation.fast_path": False}), controller=Listy())
    assert interpreted.status == "completed"


def test_a_kernel_called_as_a_module_attribute_gets_the_hint():
    """``nd.nominal_terms(...)`` in a law: numba cannot find a module's attribute; the one
    line says to call the kernel by its own name (as docs/controllers.md does)."""
    if not __import__("veloce_mj.jit", fromlist=["x"]).HAVE_NUMBA:
        pytest.skip("numba disabled (VELOCE_NO_NUMBA)")
    from veloce_mj_controllers.computed_torque import ComputedTorque

    class ByAttribute(ComputedTorque):
        name = "by_attribute"

        @staticmethod
        def law(k, t, q, q_dot, tau, p, s, tab, sig):
            nd.nominal_terms(q, q_dot, p, s)
            for j in range(4):
                tau[j] = s.dyn_h[j]

    with pytest.raises(
        ControllerDefinitionError,
        match=r"Unknown attribute 'nominal_terms'.*call a kernel by its own name",
    ):
        simulate(_ten_ms_scenario(), controller=ByAttribute())


def test_non_numeric_parameter_values_are_refused():
    with pytest.raises(ControllerDefinitionError, match=r"params field 'c' expects real"):
        Sized({"m": 1, "c": "fast"}).reset(_context())
    with pytest.raises(ControllerDefinitionError, match=r"expects real numbers, got \[1j\]"):
        Sized({"m": 1, "c": [1j]}).reset(_context())


def test_an_allocating_law_is_refused_through_the_cli_in_one_line(tmp_path):
    """Laws are compiled without numba's runtime: np.zeros in a law is exit 2, one line,
    naming the controller and saying why, and no output is left half-written."""
    plugin = tmp_path / "alloc_law.py"
    plugin.write_text(
        textwrap.dedent("""
        import numpy as np
        from veloce_mj.control.controller import Controller, register
        from veloce_mj.control.layout import Layout, vector

        @register("alloc_pd")
        class AllocPD(Controller):
            layout = Layout(table=(vector("q_d", "rad"),))
            def setup(self, context):
                return {"q_d": context.trajectory.q}
            @staticmethod
            def law(k, t, q, q_dot, tau, p, s, tab, sig):
                e = np.zeros(4)
                for j in range(4):
                    e[j] = tab.q_d[k, j] - q[j]
                    tau[j] = 100.0 * e[j]
        """)
    )
    scen = tmp_path / "alloc.toml"
    scen.write_text(
        'name = "a"\nduration = 0.1\n[controller]\nname = "alloc_pd"\n'
        '[trajectory]\nname = "appendix6"\n'
    )
    out = _cli(
        ["run", str(scen), "--out", str(tmp_path / "r"), "--quiet"],
        {"VELOCE_PLUGINS": str(plugin)},
        tmp_path,
    )
    lines = out.stderr.strip().splitlines()
    if not __import__("veloce_mj.jit", fromlist=["x"]).HAVE_NUMBA:
        assert out.returncode == 0  # interpreted, the law runs
        return
    assert out.returncode == 2 and len(lines) == 1, out.stderr
    assert "'alloc_pd': its law does not compile" in lines[0] and "allocates" in lines[0]
    assert not (tmp_path / "r" / "run.mcap").exists()


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (
            None,
            r"table field 'ff': setup gave None \(context.feedforward is None unless the "
            r"controller sets needs_feedforward = True\)",
        ),
        (np.full((3, 4), np.nan), r"table field 'ff': setup gave a non-finite value"),
        (np.inf, r"table field 'ff': setup gave a non-finite value"),
    ],
)
def test_a_field_setup_did_not_arrange_is_refused_before_the_run(value, match):
    """A law reading the feed-forward without ``needs_feedforward`` got NaN torques for the
    whole run (MuJoCo warned, the run ended at the write step, exit 2): now ``setup``'s
    values are refused when the arrays are built, one line naming the field and the fix."""
    layout = Layout(table=(vector("ff", "N m"),))

    class Owner:
        pass

    with pytest.raises(ControllerDefinitionError, match="^controller 'mine': " + match):
        layout.build(Owner, {"ff": value}, n_ticks=3, controller="mine")


def test_a_law_that_allocates_names_the_call_numba_refused():
    """numba's "No implementation of function ... found for signature:" is followed by the
    call it could not type (``zeros(int64)``): the one line keeps it, then the hint (it was
    cut at "found for signature:;")."""
    if not __import__("veloce_mj.jit", fromlist=["x"]).HAVE_NUMBA:
        pytest.skip("numba disabled (VELOCE_NO_NUMBA)")

    class Allocating(Controller):
        name = "allocating"

        @staticmethod
        def law(k, t, q, q_dot, tau, p, s, tab, sig):
            buffer = np.zeros(4)
            for j in range(4):
                tau[j] = buffer[j] - q[j]

    s = _ten_ms_scenario()
    with pytest.raises(ControllerDefinitionError) as info:
        simulate(s, controller=Allocating())
    message = str(info.value)
    assert "\n" not in message and "signature:;" not in message, message
    assert "found for signature: zeros(" in message and "a law allocates nothing" in message


def test_the_guides_context_snippet_runs_as_written():
    """The guide's ``vm.context`` snippet (docs/controllers.md, Testing), executed with the
    guide's own PlainPD: its assertion (-kp e on a 1 mrad error) holds."""
    import importlib.util

    block = re.search(r"```python\n(\s*import numpy as np\n\s*import veloce_mj as vm\n.*?)```",
                      GUIDE.read_text(), re.S)  # fmt: skip
    assert block, "the guide's vm.context snippet"
    spec = importlib.util.spec_from_file_location("guide_plain_pd", EXAMPLE)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # as an import does (the layout's types live there)
    spec.loader.exec_module(module)  # registered again by the same file: accepted
    exec(textwrap.dedent(block.group(1)), {"PlainPD": module.PlainPD})  # noqa: S102

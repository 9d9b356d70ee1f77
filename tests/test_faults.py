"""The faults a new user hit (shared/findings/newcomer.md), each a clear one-line error or a
right answer now: exit 2 naming the flag or field, no traceback, nothing half-done."""

from __future__ import annotations

import pytest

from kernels.layout import MAX_STEPS
from kernels.validate import InputError
from pipeline.cli import main
from pipeline.config import config_from_dict


def test_a_horizon_beyond_the_kernels_step_count_is_refused_before_anything_runs(capsys):
    """N3: 1.08e6 s at dt 5e-4 is more steps than the kernel's int32 counter holds; it used
    to come back as 'stopped' at t_end 0."""
    assert main(["simulate", "--t-end", "1.08e6", "--json"]) == 2
    err = capsys.readouterr().err
    assert "--t-end: at most 1.074e+06 s at --dt 0.0005" in err and "Traceback" not in err


@pytest.mark.parametrize("field", ["horizon_s", "warmup_s"])
def test_a_config_horizon_beyond_the_step_count_names_its_field(field):
    """N3b: a sweep config's horizon or warm-up (no simulate flag is named)."""
    with pytest.raises(InputError, match=rf"settings\.{field}: must be <= 1\.074e\+06 s"):
        config_from_dict({"settings": {field: 2.1475e6}})
    assert config_from_dict({"settings": {field: MAX_STEPS * 5e-4 * 0.99}})


def test_the_backend_refuses_a_step_count_it_cannot_count(ti_backend):
    from kernels import batch
    from kernels.params import load_reading

    r = load_reading("walking")
    s, d = batch.initial(r, 1)
    with pytest.raises(ValueError, match="n_steps: must be in"):
        ti_backend.simulate(r, s, batch.param_rows(r, 1), batch.exp_rows(1), d, 2**31, 5e-4)


def test_an_onset_at_t0_is_an_onset(capsys):
    assert main(["simulate", "--t-end", "0.5", "--onset", "0", "--force", "20", "--json"]) == 0
    assert '"onset_s": 0.0' in capsys.readouterr().out
    assert main(["simulate", "--onset", "-1"]) == 2


def test_an_onset_phase_on_a_reading_that_does_not_walk_says_what_to_do(capsys):
    """The literal reading falls at 1.1 s: no steady gait to take a phase from."""
    assert main(["simulate", "--model", "literal", "--phi-m", "0pi", "--t-end", "12"]) == 2
    err = capsys.readouterr().err
    assert "does not walk steadily" in err and "--onset SECONDS" in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_the_summary_line_says_model_and_fall(capsys):
    assert main(["simulate", "--t-end", "3"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("model walking: walking over 3.0 s; speed") and "n/a s" not in out
    assert main(["simulate", "--model", "literal", "--t-end", "3"]) == 0
    assert "; fell at 1.1" in capsys.readouterr().out


def test_compare_warns_when_the_two_are_not_the_same_experiment(tmp_path, capsys):
    """N7: walkers matched on their axes, but a different horizon and force grid; N6: an
    unfinished dataset is refused without naming an option compare does not have."""
    import json

    import numpy as np

    from pipeline import store
    from tests.test_report import _synthetic

    df = _synthetic(np.arange(-100, 101, 20), [0.05])
    a, b, c = (tmp_path / n for n in "abc")
    for d, prov, frame in ((a, {"horizon_s": 10.0, "dt_s": 5e-4}, df),
                           (b, {"horizon_s": 3.0, "dt_s": 5e-4}, df[df.force_N.abs() <= 60])):  # fmt: skip
        d.mkdir()
        store.write_part(d, 0, frame, prov)
    assert main(["compare", str(a), str(b), "--json"]) == 0
    warn = json.loads(capsys.readouterr().out)["warnings"]
    assert any("horizon differs: 10.0 against 3.0" in w for w in warn)
    assert any("force grid differs: 11 forces" in w for w in warn)
    assert not any("dt differs" in w for w in warn)
    assert main(["compare", str(a), str(a)]) == 0
    assert "warning" not in capsys.readouterr().err
    c.mkdir()
    store.write_part(c, 0, df, {})
    (c / "_manifest.json").write_text(json.dumps({"done": [0], "n_chunks": 2}))
    assert main(["compare", str(a), str(c)]) == 2
    err = capsys.readouterr().err
    assert "incomplete" in err and "--allow-partial" not in err


def test_the_dataset_format_is_versioned_and_checked_on_read(tmp_path, capsys):
    """A manifest records its format_version; a newer one is refused with what to do, an
    older one (0.1's, without the key) is readable but not resumed into."""
    import json
    from pathlib import Path

    import numpy as np

    from pipeline import store
    from pipeline.config import load_config
    from pipeline.run import _resume_key
    from tests.test_report import _synthetic

    out = tmp_path / "d"
    out.mkdir()
    df = _synthetic(np.arange(-40, 41, 20), [0.05])
    key = _resume_key(load_config(Path(__file__).parent.parent / "configs" / "smoke.toml"), 5)
    store.prepare(out, key, 1, overwrite=False)
    store.write_part(out, 0, df, {"dt_s": 5e-4})
    store.mark_done(out, 0)
    man = json.loads((out / "_manifest.json").read_text())
    assert man["format_version"] == store.FORMAT_VERSION == 2
    assert main(["info", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["format_version"] == 2
    (out / "_manifest.json").write_text(json.dumps({**man, "format_version": 99}))
    assert main(["info", str(out)]) == 2
    err = capsys.readouterr().err
    assert "format_version 99, written by a newer flexwalk" in err and "Traceback" not in err
    old = {k: v for k, v in man.items() if k != "format_version"}
    (out / "_manifest.json").write_text(json.dumps(old))
    assert main(["info", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["format_version"] == 1
    with pytest.raises(store.StoreError, match="format_version 1, written by an older"):
        store.prepare(out, key, 1, overwrite=False)

"""The results schema (puma_bench.core.schema) against its prose (experiments/README.md), and the one
writer / reader round trip, synthetic runs included."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from puma_bench.core import schema
from puma_bench.report.loading import load_run
from puma_bench.report.synthetic import write_run
from puma_bench.run import results

README = Path(__file__).resolve().parents[2] / "experiments" / "README.md"
_RANGES = {"kp1..kpn": ["kp{j}"], "kd1..kdn": ["kd{j}"], "kp1..kdn": ["kp{j}", "kd{j}"], "iae1..iaen": ["iae{j}"]}


def documented(name: str, config_keys_too: bool = False) -> set[str]:
    """Backticked names in README's paragraph on ``name`` (ranges like kp1..kpn as templates; the
    config keys the prose mentions, like ``archive_mc_samples``, left out)."""
    import yaml

    config_keys = set(yaml.safe_load((README.parents[1] / "conf" / "config.yaml").read_text()))
    text = README.read_text()
    start = text.index(f"`{name}`:")
    para = text[start + len(name) + 3: text.find("\n\n", start)]
    out: set[str] = set()
    for tok in re.findall(r"`([^`]+)`", para):
        tok = tok.split(":")[0].strip()
        out.update(_RANGES.get(tok, [tok] if re.fullmatch(r"[a-z_]+(\{j\}_?[a-z]*)?", tok) else []))
    return out if config_keys_too else out - config_keys


@pytest.mark.parametrize("table", schema.TABLES)
def test_readme_documents_exactly_the_schema_columns(table):
    assert documented(table) == {t for t, _ in schema.TEMPLATES[table]}


def test_readme_documents_every_summary_key():
    assert set(schema.SUMMARY_KEYS) <= documented(schema.SUMMARY, config_keys_too=True)


def test_columns_expand_the_templates_in_file_order():
    assert list(schema.columns(schema.HISTORY, 2))[-4:] == ["iae1_min", "iae1_median", "iae2_min", "iae2_median"]
    assert list(schema.columns(schema.ARCHIVE, 2)) == ["kp1", "kp2", "kd1", "kd2", "iae1", "iae2", "found_at",
                                                       "dominated_at", "final"]
    assert schema.variable_names(2) + schema.objective_names(2) == list(schema.columns(schema.POPULATION, 2))[:6]


def test_synthetic_run_is_written_by_the_writer_and_read_back(tmp_path):
    F = np.array([[1.0, 2.0, 3.0], [2.0, 1.0, 3.0], [3.0, 3.0, 0.5]])
    d = write_run(tmp_path / "r", archive_F=F, population_F=F, found_at=[1, 2, 3], pop_size=3, n_gen=0)
    for table in schema.TABLES:
        df = results.read_table(d, table, 3)
        assert {c: str(t) for c, t in df.dtypes.items()} == schema.columns(table, 3)
    summary = results.read_summary(d)
    assert summary is not None and set(schema.SUMMARY_KEYS) <= set(summary)
    run = load_run(d)
    np.testing.assert_array_equal(run.archive_F, F)
    assert run.objective_names == ["iae1", "iae2", "iae3"]


def test_the_writer_refuses_a_table_off_the_schema(tmp_path):
    import pandas as pd

    bad = pd.DataFrame({"kp1": [1.0], "kd1": [1.0], "iae1": [1.0], "found_at": [1]})   # no dominated_at, final
    with pytest.raises(ValueError, match="dominated_at"):
        results.write_table(bad, tmp_path, schema.ARCHIVE, 1)
    assert not list(tmp_path.iterdir())

"""Sphinx extension: the tables of the page reference/spec.md are generated from the pydantic
models of the spec files when the docs are built, so that the spec reference lists exactly the keys
that `granulab keys` lists (the same rows, from granulab.config.spec_reference) and cannot go stale.
The page's file holds only its title; the rest is appended here as it is read. Likewise the table of
the history's columns, wherever a page holds its marker line."""

from __future__ import annotations

import html

PAGE = "reference/spec"

INTRO = """
Every key of granulab's spec files, generated from the models that read them (the same list
as `granulab keys run`, `granulab keys prepare`, `granulab keys campaign` and `granulab keys calibration`). Units are SI (m, Pa,
kg/m³, s) unless a key's name ends in `_deg` (degrees); each key's line says its unit and the
range it accepts. A key left out takes its default; a key that is not listed here is an error.

- [Run spec](#run-spec) (`granulab run SPEC.toml`): `[sample]`, `[test]`, `[record]`, `[output]`.
- [Preparation spec](#preparation-spec) (`granulab prepare SPEC.toml`): `[material]`,
  `[particles]`, `[cloud]`, `[compaction]`; the same tables go under `[sample.prepare]` of a run spec.
- [Campaign file](#campaign-file) (`granulab sweep CAMPAIGN.toml`).
- [Calibration file](#calibration-file) (`granulab calibrate CALIBRATION.toml`); `[[parameters]]` and
  `[[curves]]` are arrays of tables (one table per parameter, per curve).
"""


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell: no pipes, no emphasis from '*' or '_', no HTML."""
    return html.escape(text, quote=False).replace("|", "\\|").replace("*", "\\*").replace("_", "\\_")


def _section(title: str, command: str, rows) -> list[str]:
    lines = ["", f"## {title}", "", command, ""]
    table_open = False
    for row in rows:
        if row.type == "table":
            lines += ["", f"### `[{row.key}]`", "", _cell(row.description), ""]
            table_open = False
            continue
        if not table_open:
            lines += ["| key | type | default | meaning |", "|---|---|---|---|"]
            table_open = True
        name = row.key.rsplit(".", 1)[-1]
        lines.append(f"| `{name}` | {_cell(row.type)} | `{row.default}` | {_cell(row.description)} |")
    return lines


def spec_reference_page() -> str:
    """The Markdown of the spec reference page."""
    from granulab.config import CalibrationSpec, CampaignSpec, PreparationSpec, RunSpec, spec_reference

    lines = [INTRO]
    lines += _section("Run spec", "Read by `granulab run SPEC.toml` and `granulab.api.run`.", spec_reference(RunSpec))
    lines += _section("Preparation spec", "Read by `granulab prepare SPEC.toml`.",
                      spec_reference(PreparationSpec))
    lines += _section("Campaign file", "Read by `granulab sweep CAMPAIGN.toml`.", spec_reference(CampaignSpec))
    lines += _section("Calibration file", "Read by `granulab calibrate CALIBRATION.toml` "
                      "([calibration](../tutorial_calibration.md)).", spec_reference(CalibrationSpec))
    return "\n".join(lines) + "\n"


HISTORY_MARKER = "<!-- generated: history columns -->"


def history_columns_table() -> str:
    """The Markdown table of the history's columns: name, unit and meaning, as the runs write them."""
    from granulab.lab.compression import HISTORY_COLUMNS

    rows = ["| column | unit | what it is |", "|---|---|---|"]
    rows += [f"| `{name}` | {_cell(unit)} | {_cell(text)} |" for name, unit, text in HISTORY_COLUMNS]
    return "\n".join(rows)


def _generate(app, docname, source):
    if docname == PAGE:
        source[0] += spec_reference_page()
    if HISTORY_MARKER in source[0]:
        source[0] = source[0].replace(HISTORY_MARKER, history_columns_table())


def setup(app):
    app.connect("source-read", _generate)
    return {"parallel_read_safe": True, "parallel_write_safe": True}

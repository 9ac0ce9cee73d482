"""``twin import FIELD [-o FIELD.mcap] [--mapping MAP.toml] [--json] [--force]``.

Reads a field log (CSV or MCAP, :mod:`twin.io.field`), prints its import report (every
gap, NaN, duplicated or out-of-order time stamp, clipped run and missing channel, with
row numbers) and, with ``-o``, writes it as a twin MCAP log (topics ``/field/...``,
the input file and the mapping attached). The input is only read; an existing output
is kept unless ``--force``; the output is written to a temporary file and renamed, so
a failed import leaves nothing half-written.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from twin.commands import jsonout
from twin.outputs import check_output, file_name, input_name, written_atomically


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("field", type=input_name, metavar="FIELD", help="field log: CSV or MCAP")
    parser.add_argument("-o", "--output", type=file_name, metavar="OUT.mcap",
                        help="write the imported log here (without it: report only)")
    parser.add_argument("--mapping", type=input_name, metavar="MAP.toml",
                        help="column names of another logger -> canonical names and units")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--force", action="store_true", help="overwrite OUT.mcap")


def execute(args: argparse.Namespace) -> int:
    from twin.io.field import load_mapping, read_field_log, write_field_mcap

    source = Path(args.field)
    mapping = load_mapping(args.mapping) if args.mapping else None
    out = Path(args.output) if args.output else None
    if out is not None:
        check_output(out, field="-o", force=args.force, suffix=".mcap",
                     inputs={"field log": source,
                             "--mapping file": Path(args.mapping) if args.mapping else None})
    log = read_field_log(source, mapping)
    written = None
    if out is not None:
        attachments = {source.name: ("text/csv" if source.suffix.lower() != ".mcap"
                                     else "application/octet-stream", source.read_bytes())}
        if args.mapping:
            attachments[Path(args.mapping).name] = ("application/toml",
                                                    Path(args.mapping).read_bytes())
        with written_atomically(out, replace=args.force) as part:
            written = write_field_mcap(log, part, attachments=attachments)
    if args.json:
        report = log.report.to_dict()
        if out is not None:
            report["output"] = {"path": str(out), "messages": written}
        print(jsonout.dumps(report, indent=1))
        return 0
    for line in log.report.lines():
        print(line)
    if out is not None and written is not None:
        topics = ", ".join(f"{t} ({n})" for t, n in written.items())
        print(f"wrote {out}: {topics}")
    return 0


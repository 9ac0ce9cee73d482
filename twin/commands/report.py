"""``twin report RUN.mcap -o DIR [--force] [--json]``: the plots and figures of one run.

Writes ``DIR/index.html`` with the log's metadata and figures computed from its channels,
and ``hydraulics.png`` (thesis Fig. 7.34 b-j), ``motion.png``, ``flows.png``,
``energy.png`` and ``soil.png`` (when the bucket touched soil), for the topics the log has
(:mod:`twin.analysis.run_report`). Files of an earlier report in DIR are never replaced
without ``--force``; a report that fails leaves DIR as it was. ``--json`` prints one JSON
object (report path, files, figures with units in the keys). User errors exit 2.
"""

from __future__ import annotations

import argparse

from twin.commands import jsonout
from twin.outputs import folder_name, input_path

FIELD = "-o"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=input_path, metavar="RUN.mcap", help="run log (MCAP)")
    parser.add_argument("-o", "--out", type=folder_name, required=True, metavar="DIR",
                        help="folder for index.html and the PNGs")
    parser.add_argument("--force", action="store_true",
                        help="replace the files of an earlier report in DIR")
    parser.add_argument("--json", action="store_true",
                        help="print the report's path, files and figures as JSON")
    parser.add_argument("--recover", action="store_true",
                        help="read a truncated log (killed run) up to its last complete chunk")


def execute(args: argparse.Namespace) -> int:
    from twin.analysis.report_folder import INDEX, check_report_dir
    from twin.analysis.run_report import REMEDY, REPORT_PNGS

    # the folder before the log is read: a wrong -o costs nothing. Every file a report may
    # write (or, with --force, remove) is checked against the log: a log called motion.png
    # in DIR was replaced by the plot
    files = [args.out / name for name in (INDEX, *sorted(REPORT_PNGS))]
    check_report_dir(args.out, files, field=FIELD, force=args.force, expected=REMEDY,
                     inputs={"input log": args.log})
    from twin.analysis.run_report import write_run_report
    from twin.io.reader import RunLog

    log = RunLog.open(args.log, recover=args.recover)
    report = write_run_report(log, args.out, force=args.force, field=FIELD)
    if args.json:
        print(jsonout.dumps({"log": str(args.log), **report.to_json()}, indent=1))
        return 0
    print(f"twin report: wrote {report.index} ({', '.join(f.name for f in report.files[:-1])})")
    for topic in report.missing:
        print(f"twin report: note: the log has no {topic}: not drawn")
    return 0

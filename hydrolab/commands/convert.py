"""``hydrolab convert``: another DAQ's export -> a hydrolab log, through a channel map."""

from __future__ import annotations

from hydrolab.commands._common import out_path

ORDER = 22


def register(sub):
    p = sub.add_parser(
        "convert", help="read a DAQ export through a channel map and write a hydrolab log",
        description="Read a delimited-text export of another data-acquisition layout (its "
                    "column names, units, delimiter) through a channel-mapping file (TOML; "
                    "see docs/formats.md) and write a validated hydrolab log (CSV, SI units).")
    p.add_argument("export", help="the DAQ export (delimited text with a header row)")
    p.add_argument("--map", required=True, help="channel-mapping file (TOML, "
                                                "hydrolab-channels = 1)")
    p.add_argument("--out", required=True, type=out_path, help="output log (CSV)")
    p.set_defaults(func=run)


def run(args) -> int:
    from hydrolab.io.channels import read_mapped
    from hydrolab.io.logs import write_log

    log = read_mapped(args.export, args.map)
    write_log(log, args.out)
    print(f"{args.out}: {log.n} samples, {log.mass:g} kg, ps {log.supply_pressure / 1e6:g} MPa "
          f"(from {args.export} via {args.map})")
    return 0

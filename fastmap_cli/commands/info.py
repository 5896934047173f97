"""`fastmap info`: summarise an MCAP log; report damage and write a repaired copy."""

from __future__ import annotations

from pathlib import Path

import click

from fastmap_cli.errors import UserError


@click.command("info")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--recover", "do_recover", is_flag=True, help="Write a complete, indexed copy of every recoverable message (needs -o).")
@click.option("-o", "--output", type=click.Path(path_type=Path), help="Where --recover writes the repaired log.")
def command(log: Path, do_recover: bool, output: Path | None) -> None:
    """Summarise LOG: channels, message counts, duration, source and robot.

    A damaged log (e.g. a recording that was killed, a chunk or attachment failing its CRC)
    is reported with the number of messages that can be recovered, and the exit status is 1;
    `--recover -o FIXED.mcap` writes them, with the log's own schemas, to a new file.

    \b
      fastmap info run.mcap
      fastmap info crashed.mcap --recover -o fixed.mcap
    """
    from fastmap_cli.log import LogReader, recover
    from fastmap_cli.log.summary import describe

    if do_recover and output is None:
        raise UserError("--recover", "needs -o/--output FIXED.mcap")
    if output is not None and not do_recover:
        raise UserError("-o", "only used with --recover")
    reader = LogReader(log)
    for line in describe(reader):
        click.echo(line)
    if do_recover:
        if output.resolve() == log.resolve():
            raise UserError(output, "refusing to overwrite the damaged input; choose another -o")
        n = recover(log, output)
        click.echo(f"recovered: {n} messages -> {output}")
    elif reader.damaged:
        click.get_current_context().exit(1)

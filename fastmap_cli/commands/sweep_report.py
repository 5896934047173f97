"""`fastmap sweep-report SWEEP_DIR`: the summary table of a sweep, sorted, and a PNG plot."""

from __future__ import annotations

import click

from fastmap_cli.errors import UserError


@click.command("sweep-report")
@click.argument("sweep_dir", metavar="SWEEP_DIR", type=click.Path(file_okay=True, dir_okay=True))
@click.option("--sort", "sort_key", default="ate_m", show_default=True, metavar="COLUMN",
              help="Column to sort by (a metric such as ate_m, a parameter, seconds, ...). Missing values last.")
@click.option("--desc", is_flag=True, help="Sort from largest to smallest.")
@click.option("--columns", default=None, metavar="A,B,...",
              help="Columns to show, or 'all' [default: swept parameters, status, main metrics, seconds, peak memory].")
@click.option("--plot", "plot_path", default=None, metavar="PNG", type=click.Path(dir_okay=False),
              help="Also write a plot of ATE and seconds per iteration against particles to this PNG.")
@click.option("--x", "x_key", default="particles", show_default=True, metavar="COLUMN",
              help="Parameter on the plot's horizontal axis.")
def command(sweep_dir: str, sort_key: str, desc: bool, columns: str | None, plot_path: str | None,
            x_key: str) -> None:
    """Print the summary table of the sweep in SWEEP_DIR (the folder given to
    `fastmap slam ... -o SWEEP_DIR`, or its summary.json), sorted by --sort.

    \b
      fastmap sweep-report sweep/ --sort ate_m --plot sweep.png
    """
    from fastmap_cli.sweep.report import default_columns, format_table, plot_sweep, sort_rows
    from fastmap_cli.sweep.summary import read_summary

    if plot_path:
        from fastmap_cli.outputs import check_output_file

        check_output_file(plot_path)
    all_columns, rows, sweep = read_summary(sweep_dir)
    if sort_key == "ate_m" and "ate_m" not in all_columns:
        sort_key = "job_id"  # the default metric is absent (e.g. logs without truth)
    ordered = sort_rows(rows, sort_key, all_columns, descending=desc)
    if columns == "all":
        shown = all_columns
    elif columns:
        shown = [c.strip() for c in columns.split(",") if c.strip()]
        unknown = [c for c in shown if c not in all_columns]
        if unknown:
            raise UserError("--columns", f"no column {unknown[0]!r} (columns: {', '.join(all_columns)})")
    else:
        shown = default_columns(all_columns, rows, sweep, sort_key)
    click.echo(format_table(ordered, shown))
    n_done = sum(r.get("status") == "done" for r in rows)
    n_failed = sum(r.get("status") == "failed" for r in rows)
    click.echo(f"{len(rows)} jobs: {n_done} done, {n_failed} failed, {len(rows) - n_done - n_failed} pending; "
               f"sorted by {sort_key}{' (descending)' if desc else ''}", err=True)
    if plot_path:
        if x_key not in all_columns:
            raise UserError("--x", f"no column {x_key!r} in this sweep")
        from fastmap_cli.outputs import writing

        with writing(plot_path):
            out = plot_sweep(rows, sweep, plot_path, x=x_key)
        click.echo(f"plot: {out}", err=True)

"""The figures of ``armdyn bench`` as a text table or Markdown, with the machine they ran on."""

from __future__ import annotations

import datetime
import os
import sys

import numpy as np
import pinocchio as pin

from armdyn import __version__
from armdyn.bench.cases import Result
from armdyn.codegen.compiler import compiler


def table(results: list[Result]) -> str:
    """Return the results as a readable text table."""
    head = f"{'case':<20} {'n':>3} {'armdyn µs':>12} {'baseline µs':>12} {'ratio':>7}  baseline"
    rows = [head, "-" * len(head)]
    for r in results:
        rows.append(
            f"{r.case:<20} {r.n:>3} {r.armdyn_us:>12.3f} {r.baseline_us:>12.3f} "
            f"{r.ratio:>7.3f}  {r.baseline}"
        )
    return "\n".join(rows)


def markdown(results: list[Result]) -> str:
    """Return the results as a Markdown table (docs/benchmarks.md): date, version, machine."""
    today = datetime.date.today().isoformat()
    rows = [
        f"Measured with `armdyn bench` (armdyn {__version__}) on {today}, {machine()}.",
        "",
        "| case | n | armdyn µs | baseline | baseline µs | ratio |",
        "| --- | ---: | ---: | --- | ---: | ---: |",
    ]
    for r in results:
        rows.append(
            f"| {r.case} | {r.n} | {r.armdyn_us:.3g} | {r.baseline} | "
            f"{r.baseline_us:.3g} | {r.ratio:.3g} |"
        )
    return "\n".join(rows)


def machine() -> str:
    """Return one line naming this machine: cores, CPU, Python, pin, numpy, C compiler."""
    cpu = "unknown CPU"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    cc = compiler()
    return (
        f"{os.cpu_count()} cores (nproc), {cpu}; Python {sys.version.split()[0]}, "
        f"pin {pin.__version__}, numpy {np.__version__}; closed forms compiled by "
        f"{os.path.basename(cc) if cc else 'no C compiler (numpy)'}"
    )

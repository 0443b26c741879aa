"""One line naming the machine a benchmark ran on: the CPU, its vector and matrix units, cores."""

import os
import platform

_UNITS = ("avx2", "avx512f", "avx512_bf16", "amx_bf16")   # what decides fp32 / bf16 speed on a CPU


def cpu_flags() -> set:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def machine() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    units = [u for u in _UNITS if u in cpu_flags()]
    try:
        import torch
        capability = f"torch CPU capability {torch.backends.cpu.get_cpu_capability()}"
    except ImportError:
        capability = "torch not installed"
    return (f"{model} ({', '.join(units) or 'no AVX2'}; {capability}), {os.cpu_count()} cores, "
            f"Python {platform.python_version()}")


def portable_argument(arg: str) -> str:
    """An argument as a results file should show it: a path outside the repository (the user's
    own data) becomes ``<its name>``, since nobody else has that folder."""
    from pathlib import Path
    repo = Path(__file__).resolve().parents[1]
    key, sep, value = arg.partition("=") if "=" in arg and not arg.startswith("-") else ("", "", arg)
    path = Path(value)
    if value and path.exists() and repo not in path.resolve().parents and path.resolve() != repo:
        value = f"<{path.resolve().name}>"
    return f"{key}{sep}{value}"


def save_results(name: str, tables: dict, command: str, date: str | None = None, results_dir=None) -> str:
    """Write ``results_dir/NAME.json`` (default ``benchmarks/results``), atomically: the Markdown
    tables with the date (default today), this machine and the command, for ``report.py`` to
    check the README against."""
    import datetime
    import json
    from pathlib import Path
    out = Path(results_dir) if results_dir is not None else Path(__file__).resolve().parent / "results"
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
    result = {"name": name, "date": date or datetime.date.today().isoformat(), "machine": machine(),
              "command": command, "tables": {k: v.strip() + "\n" for k, v in tables.items()}}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result, indent=1) + "\n")
    tmp.replace(path)
    return str(path)


def record_results(name: str, tables: dict, argv=None) -> str:
    """A benchmark's Markdown tables to ``benchmarks/results/NAME.json``, with the command it ran."""
    import re
    import shlex
    import sys
    from pathlib import Path
    argv = sys.argv if argv is None else argv
    plain = re.compile(r"[\w@%+=:,./<>\[\]-]+")           # shown as it is; anything else shell-quoted
    command = "python " + " ".join(a if plain.fullmatch(a) else shlex.quote(a)
                                   for a in [f"benchmarks/{Path(argv[0]).name}", *map(portable_argument, argv[1:])])
    return save_results(name, tables, command)


def markdown_tables(text: str) -> dict:
    """The Markdown tables in a benchmark's printed output, in order: ``table1``, ``table2``, ...
    (each with the lines right after it that are not blank, its notes)."""
    tables, current = {}, []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            current.append(line)
        elif current:
            tables[f"table{len(tables) + 1}"] = "\n".join(current) + "\n"
            current = []
    return tables


class recorded:
    """``with recorded("grasp_metric"):`` around a benchmark's main: what it prints still goes
    to the terminal, and its Markdown tables are written to ``benchmarks/results/NAME.json``."""

    def __init__(self, name: str):
        self.name = name

    def __enter__(self):
        import io
        import sys
        self._stdout, self._buffer = sys.stdout, io.StringIO()

        class Tee(io.TextIOBase):
            def write(inner, text):
                self._stdout.write(text)
                return self._buffer.write(text)

            def flush(inner):
                self._stdout.flush()
        sys.stdout = Tee()
        return self

    def __exit__(self, kind, value, traceback):
        import sys
        sys.stdout = self._stdout
        if kind is None:
            tables = markdown_tables(self._buffer.getvalue())
            if tables:
                print("results:", record_results(self.name, tables))
        return False


def run_main(main) -> None:
    """Run a benchmark's ``main``: a bad file or setting the user named (the project's
    ``DataFormatError`` or ``SettingsError``, or a missing file) ends it with one line and exit
    status 2, as the project's commands do, not with a traceback."""
    import sys
    from pathlib import Path
    from tvgd.errors import DataFormatError, SettingsError
    try:
        main()
    except (DataFormatError, SettingsError, FileNotFoundError) as e:
        print(f"{Path(sys.argv[0]).name}: {e}", file=sys.stderr)
        sys.exit(2)

"""``--help`` of every entry point: the settings the chosen pipeline reads, each with its value and
a one-line description, and nothing it ignores.

The descriptions are the YAML comments in ``conf/``, each written once where its key is set
(``describe`` says which other file a key may borrow its comment from). What each pipeline reads
is declared once, in ``READS``; ``tests/test_help.py`` checks that every listed key is described
and is read by the pipeline's code, and that no key of another pipeline is listed.
"""

from __future__ import annotations

import re
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

CONF = Path(__file__).resolve().parents[2] / "conf"


@dataclass(frozen=True)
class Reads:
    """What one pipeline reads: dotted prefixes of its settings (``"study"`` covers ``study.*``) and
    the config groups it takes, with the options that fit it."""
    settings: tuple[str, ...]
    groups: dict[str, tuple[str, ...]] = field(default_factory=dict)
    ignores: tuple[str, ...] = ()      # keys its config holds that it does not read (a shared group's)


_TRAINING_GROUPS = {"data": ("grasp",), "model": ("ggcnn", "grconvnet", "ugnet"), "trainer": ("default",),
                    "callbacks": ("default", "ema"), "logger": ("tensorboard",)}

# keyed by the config's ``pipeline`` (train.py, evaluate.py) or by the entry point's config name (the data tools,
# which read every key of their own config: they list ``settings=("*",)``)
READS: dict[str, Reads] = {
    "grasp_training": Reads(("task_name", "seed", "input_size", "split", "folds", "fold", "ckpt_path", "init_from",
                             "test", "paths.cache_dir", "data", "model", "trainer", "callbacks", "logger"),
                            _TRAINING_GROUPS),
    "stability": Reads(("task_name", "seed", "final_model", "workers", "progress", "paths.cache_dir", "data",
                        "study", "closed_loop"), {"data": ("stability_bench", "tactile_table")}),
    "contact_learning": Reads(("task_name", "seed", "variant", "policy", "paper_rule_beside", "baselines", "runs", "attempts", "window", "k",
                               "resume_from", "workers", "progress", "td3", "task")),
    "height_vae": Reads(("task_name", "seed", "workers", "progress", "val_fraction", "batch_size", "vae", "lr",
                         "beta", "log_images", "paths.cache_dir", "data", "trainer", "logger", "callbacks"),
                        {"data": ("height_vae_bench",), "trainer": ("default",), "logger": ("tensorboard",)}),
    "height_regressor": Reads(("task_name", "seed", "vae_path", "regressors", "folds", "final_regressor", "workers",
                               "progress", "paths.cache_dir", "data", "evaluation"), {"data": ("height_bench",)}),
    "grasp_test": Reads(("task_name", "ckpt_path", "data_path", "split", "test_fraction", "n_figures", "precision",
                         "accelerator", "devices", "batch_size", "test_time_rotations")),
    "plan": Reads(("task_name", "ckpt_path", "image", "depth", "n_grasps", "precision", "test_time_rotations")),
    "force_control": Reads(("task_name", "ckpt_path", "precision", "workers", "progress", "force_control", "test")),
    "compare": Reads(("*",)),
    "build_grasp_dataset": Reads(("*",), {"source": ("cornell", "jacquard")}),
    "build_sim_grasp_dataset": Reads(("*",), {"camera": ("bench", "cornell", "jacquard")}),
    # the data group's path (which file an experiment loads) and kind mean nothing to the builders, which write out=
    "build_height_dataset": Reads(("*",), {"data@_global_": ("height_bench", "height_vae_bench")}, ("path",)),
    "build_stability_dataset": Reads(("*",), ignores=("path", "kind")),
    "convert_mesh_assets": Reads(("*",)),
    "cornell_pcd_to_depth": Reads(("*",)),
}
# which entry point runs each pipeline of train.py / evaluate.py
ENTRY_POINT = {"grasp_training": "train", "stability": "train", "contact_learning": "train", "height_vae": "train",
               "height_regressor": "train", "grasp_test": "evaluate", "plan": "evaluate", "force_control": "evaluate"}
# set by the configs themselves, never by a user: not listed
DERIVED = frozenset({"pipeline", "paths.output_dir"})


# ---------------------------------------------------------------------------- the YAML comments

_KEY = re.compile(r"^(\s*)([A-Za-z_][\w@/.-]*)\s*:(.*)$")


def _split_comment(text: str) -> tuple[str, str | None]:
    """``value  # comment`` -> (value, comment); a ``#`` inside quotes or not after a space is the value's."""
    quote = None
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or text[i - 1] in " \t"):
            return text[:i].rstrip(), text[i + 1:].strip()
    return text.rstrip(), None


@dataclass
class YamlFile:
    """One file of ``conf/``: its header (the comment lines it opens with, ``# @package`` aside), its
    defaults list, the description of each key (dotted, relative to the file's package) and its
    settings as parsed (without ``defaults`` and ``hydra``)."""
    path: Path
    header: list[str]
    descriptions: dict[str, str]
    defaults: list
    data: dict

    @property
    def keys(self) -> set[str]:
        """Its settings' dotted keys."""
        return set(_leaves(self.data))


def read_yaml_comments(path: Path) -> YamlFile:
    import yaml
    source = path.read_text()
    lines = source.splitlines()
    header: list[str] = []
    i = 0
    while i < len(lines) and lines[i].lstrip().startswith("#"):          # the file's own description
        text = lines[i].lstrip()[1:]
        text = (text[1:] if text.startswith(" ") else text).rstrip()
        if not text.startswith("@package"):
            header.append(text)
        i += 1
    descriptions: dict[str, str] = {}
    stack: list[tuple[int, str]] = []          # (indent, key) of the keys that enclose the current line
    leading: list[str] = []                    # comment lines right above a key
    last: tuple[str, int] | None = None        # the key whose inline comment the next comment lines continue
    for line in lines[i:]:
        stripped = line.strip()
        indent = len(line) - len(line.lstrip())
        if not stripped:
            leading, last = [], None
            continue
        if stripped.startswith("#"):
            text = stripped[1:].strip()
            if last is not None and indent > last[1]:
                descriptions[last[0]] += " " + text
            else:
                leading.append(text)
                last = None
            continue
        if stripped.startswith("-"):           # a block list's item (the defaults list)
            leading, last = [], None
            continue
        m = _KEY.match(line)
        if not m:
            leading, last = [], None
            continue
        while stack and stack[-1][0] >= indent:
            stack.pop()
        stack.append((indent, m.group(2)))
        dotted = ".".join(k for _, k in stack)
        _, comment = _split_comment(m.group(3))
        text = " ".join(leading + ([comment] if comment else []))
        if text and stack[0][1] not in ("defaults", "hydra"):
            descriptions[dotted] = text
            last = (dotted, indent) if comment else None
        else:
            last = None
        leading = []
    data = yaml.safe_load(source) or {}
    defaults = data.get("defaults") or []
    return YamlFile(path, header, descriptions, defaults,
                    {k: v for k, v in data.items() if k not in ("defaults", "hydra")})


# ---------------------------------------------------------------------------- the composed config

@dataclass
class Composed:
    """A config as the entry point composes it, with the files it came from (lowest precedence
    first) and the package each file's keys land under."""
    config_name: str
    cfg: object                                # the DictConfig, without the hydra node
    choices: dict[str, str | None]
    files: list[tuple[Path, str]]              # (file, package: "" for the root)
    run_dir: str = ""                          # hydra.run.dir as written (it names the run by ${task_name})


def _package(path: Path, conf: Path, placed: str | None) -> str:
    """Where a group file's keys land: where the defaults list placed it (``data@_global_``), else
    its ``# @package`` header, else its group."""
    from .cli import declared_package
    group = ".".join(path.parent.relative_to(conf).parts)
    if placed is not None:
        return "" if placed in ("_global_", "_here_") else placed
    declared = declared_package(path.read_text(), group)
    return group if declared is None else declared


def _group_files(conf: Path, group: str, option: str, placed: str | None) -> list[tuple[Path, str]]:
    """The option's file after the files its own defaults list pulls in from the same group."""
    path = conf / group.replace(".", "/") / f"{option}.yaml"
    if not path.is_file():
        return []
    files: list[tuple[Path, str]] = []
    before = True
    for entry in read_yaml_comments(path).defaults:
        if entry == "_self_":
            before = False
        elif isinstance(entry, str) and before:
            files += _group_files(conf, group, entry, placed)
    return files + [(path, _package(path, conf, placed))]


def compose_config(config_name: str, overrides: list[str], conf: Path = CONF) -> Composed:
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf, open_dict
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        cfg = compose(config_name, overrides=overrides, return_hydra_config=True)
    choices = {k: v for k, v in OmegaConf.to_container(cfg.hydra.runtime.choices).items()
               if not k.startswith("hydra/")}
    run_dir = str(OmegaConf.to_container(cfg.hydra.run, resolve=False).get("dir", ""))
    with open_dict(cfg):
        del cfg["hydra"]
    files: list[tuple[Path, str]] = []
    experiment = None
    for key, option in reversed(list(choices.items())):      # Hydra lists the last-composed group first
        if option is None:
            continue
        group, _, placed = key.partition("@")
        if group == "experiment":
            experiment = _group_files(conf, group, option, placed or None)
            continue
        files += _group_files(conf, group, option, placed or None)
    files.append((conf / f"{config_name}.yaml", ""))
    files += experiment or []
    return Composed(config_name, cfg, choices, files, run_dir)


def describe(composed: Composed, conf: Path = CONF) -> dict[str, str]:
    """Each dotted key's description, written once: from the composed file of highest precedence
    that describes it; else from another option of the same group that sets exactly the same keys
    or makes the same object (``_target_``): ``camera=cornell`` borrows what ``camera/bench.yaml``
    says, ``model=ggcnn`` what ``model/ugnet.yaml`` says of the module's arguments; else, for a
    key no composed file of its group sets (an experiment's own ``callbacks.model_checkpoint.*``
    where the callbacks group is off), from that group's files."""
    found: dict[str, str] = {}
    composed_keys: set[str] = set()

    def add(path: Path, package: str) -> None:
        for key, text in read_yaml_comments(path).descriptions.items():
            found.setdefault(f"{package}.{key}" if package else key, text)

    for path, package in reversed(composed.files):            # the highest precedence first
        add(path, package)
    group_files = [(read_yaml_comments(path), package) for path, package in reversed(composed.files)
                   if path.parent != conf and path.parent.name != "experiment"]
    for f, package in group_files:
        composed_keys |= {f"{package}.{k}" if package else k for k in f.keys}
    for f, package in group_files:
        target = f.data.get("_target_")
        for sibling in map(read_yaml_comments, sorted(f.path.parent.glob("*.yaml"))):
            same_target = target is not None and sibling.data.get("_target_") == target
            if sibling.path != f.path and (same_target or sibling.keys == f.keys):
                add(sibling.path, package)
    for top in sorted({k.split(".")[0] for k in _leaves(composed.cfg)}):
        group = conf / top
        if not group.is_dir():
            continue
        for path in sorted(group.glob("*.yaml")):
            package = _package(path, conf, None)
            for dotted, text in read_yaml_comments(path).descriptions.items():
                dotted = f"{package}.{dotted}" if package else dotted
                if dotted not in composed_keys:
                    found.setdefault(dotted, text)
    return found


def _leaves(cfg) -> dict[str, object]:
    """Dotted key -> raw value (interpolations unresolved) of every setting of a config or a parsed
    file; ``_target_`` and the like are the code's, not a user's."""
    from omegaconf import DictConfig, OmegaConf
    out: dict[str, object] = {}

    def walk(node, prefix):
        if isinstance(node, dict) and node:
            for k, v in node.items():
                if not str(k).startswith("_"):
                    walk(v, f"{prefix}.{k}" if prefix else str(k))
        else:
            out[prefix] = node
    walk(OmegaConf.to_container(cfg, resolve=False) if isinstance(cfg, DictConfig) else cfg, "")
    return out


def fixed_groups(composed: Composed, conf: Path = CONF) -> set[str]:
    """The config groups the chosen experiment sets itself (``override /model: ggcnn``): not the
    user's to switch."""
    experiment = composed.choices.get("experiment")
    if not experiment:
        return set()
    entries = read_yaml_comments(conf / "experiment" / f"{experiment}.yaml").defaults
    return {k.split()[-1].lstrip("/") for e in entries if isinstance(e, dict) for k in e if k.startswith("override")}


def pipeline_of(composed: Composed) -> str:
    return str(composed.cfg.get("pipeline") or composed.config_name)


def listed_settings(composed: Composed) -> dict[str, object]:
    """The settings ``--help`` lists: those the pipeline reads, by ``READS``."""
    reads = READS[pipeline_of(composed)]

    def wanted(key: str, value) -> bool:
        if isinstance(value, str) and re.fullmatch(r"\$\{[\w.]+\}", value):   # data.split: ${split}, set there
            return False
        def under(patterns):
            return any(p == "*" or key == p or key.startswith(p + ".") for p in patterns)
        return key not in DERIVED and under(reads.settings) and not (reads.ignores and under(reads.ignores))
    found = {k: v for k, v in _leaves(composed.cfg).items() if wanted(k, v)}
    return dict(sorted(found.items(), key=lambda kv: "." in kv[0]))    # top-level settings, then the sections


# ---------------------------------------------------------------------------- the text

def _value(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{}"
    return str(v)


def _script(config_name: str) -> str:
    return f"python {config_name}.py" if config_name in ("train", "evaluate", "compare") \
        else f"python data_tools/{config_name}.py"


def help_text(config_name: str, overrides: list[str], conf: Path = CONF, width: int = 100) -> str:
    composed = compose_config(config_name, overrides, conf)
    pipeline = pipeline_of(composed)
    reads = READS[pipeline]
    described = describe(composed, conf)
    experiment = composed.choices.get("experiment")
    command = " ".join([_script(config_name), *overrides])
    header_file = conf / "experiment" / f"{experiment}.yaml" if experiment else conf / f"{config_name}.yaml"
    out = [f"{command}   (pipeline: {pipeline})", ""]
    out += [f"  {line}" for line in read_yaml_comments(header_file).header]

    if reads.groups:
        out += ["", "Config groups (group=option):"]
        fixed = fixed_groups(composed, conf)
        for group, options in reads.groups.items():
            current = composed.choices.get(group)
            where = f"set by +experiment={experiment}" if group in fixed else f"options: {', '.join(options)}"
            out.append(f"  {group}: {_value(current)}   ({where})")
    if config_name in ("train", "evaluate") and not experiment:
        out += ["", f"Experiments ({_script(config_name)} +experiment=NAME; each has its own --help):"]
        for path in sorted((conf / "experiment").glob("*.yaml")):
            text = read_yaml_comments(path)
            name = re.search(r"^pipeline:\s*(\S+)", path.read_text(), re.M)
            if ENTRY_POINT.get(name.group(1) if name else "grasp_training") == config_name:
                out.append(f"  {path.stem:<20} {text.header[0] if text.header else ''}")

    out += ["", "Settings (key=value on the command line; the value now, then what it does):"]
    section = None
    for key, value in listed_settings(composed).items():
        top = key.split(".")[0] if "." in key else None
        if top != section and top is not None:
            title = described.get(top)
            out.append(f"  [{top}]" + (f"  {title}" if title else ""))
        section = top
        out.append(f"  {key} = {_value(value)}" + ("   (required)" if value == "???" else ""))
        text = described.get(key, "(no description)")
        out += textwrap.wrap(text, width, initial_indent=" " * 6, subsequent_indent=" " * 6)
    out += ["", f"The run's folder (logs, figures, outputs): hydra.run.dir={composed.run_dir}",
            "Hydra's own options: --hydra-help."]
    return "\n".join(out) + "\n"


def first_of_each_sweep(overrides: list[str]) -> list[str]:
    """A multirun's overrides (``seed=0,1,2``, ``lr=range(1,4)``) with each sweep at its first
    value: ``--help`` describes the settings of the sweep's first run."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    out = []
    for override in OverridesParser.create().parse_overrides(overrides):
        if override.is_sweep_override():
            key = override.input_line.split("=", 1)[0]
            out.append(f"{key}={next(iter(override.sweep_string_iterator()))}")
        else:
            out.append(override.input_line)
    return out


def print_help_if_asked(config_name: str, argv: list[str] | None = None, conf: Path = CONF) -> None:
    """``--help`` / ``-h`` anywhere on the command line: print ``help_text`` and exit."""
    argv = sys.argv[1:] if argv is None else argv
    if "--help" not in argv and "-h" not in argv:
        return
    try:
        text = help_text(config_name, first_of_each_sweep([a for a in argv if not a.startswith("-")]), conf)
    except Exception as e:                     # a bad override: Hydra's own one-line message
        print(f"bad setting: {str(e).splitlines()[0]}", file=sys.stderr)
        sys.exit(2)
    print(text, end="")
    sys.exit(0)

"""Every command in README.md and docs/*.md is valid as written.

The fenced blocks marked sh, bash, shell or console are split into command lines (backslash
continuations joined, comments after `#` dropped; in console blocks only the `$ ` lines) and
each command is checked by what it runs:

* `build/restir ...` / `restir ...`: run with `--dry-run` appended, in a scratch folder that
  links the repository's files, in document order (so `mkdir -p out` before them counts); the
  folder of a render/reference/bench `--out` must exist by then, and the command must exit 0,
  print what it would do, and write no file. `--help` / `--version` lines run as
  they are.
* `build/restir_tests ...`: must list at least one test for its `--gtest_filter`.
* `restir-study ...`: parsed with the study's own parser (`cli.build_parser()`), then its
  preset, methods, scenes and `--set` items are checked; nothing is rendered.
* `restir-view ...`: parsed with the viewer's parser, its scene loaded and its methods and keys
  made into renderers at a tiny size; nothing is served.
* `python ... script.py` / `python -m module`: the script must exist / the module be importable.
* scripts (`./scripts/run.sh`, `scripts/bench.sh`, with environment variables before them or
  not): the file must exist and be executable; it is not run.
* anything else must be in KNOWN_HARMLESS, or the test fails naming the document, the line
  and the command, so a new document cannot carry a broken command unnoticed.

Relative links between the documents (files and #anchors) are checked too.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import re
import shlex
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

from conftest import ROOT, restir_bin

SHELL_LANGS = {"sh", "bash", "shell", "console"}
RESTIR_NAMES = {"build/restir", "./build/restir", "restir"}
RESTIR_TESTS_NAMES = {"build/restir_tests", "./build/restir_tests", "restir_tests"}
STUDY_NAMES = {"restir-study", ".venv/bin/restir-study"}
VIEW_NAMES = {"restir-view", ".venv/bin/restir-view"}
PYTHON_NAMES = {"python", "python3", ".venv/bin/python", ".venv/bin/python3"}
# Commands a document may show that need no check: they change nothing the project depends on.
KNOWN_HARMLESS = {"cd", "mkdir", "ls", "cat", "cp", "echo", "git"}
BUILTIN_SCENES = {"cornell", "city", "mess", "monkey", "atrium", "fairground"}
OPERATORS = {"&&", "||", ";", "|", "&"}
ENV_ASSIGNMENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*=")
DRY_RUN_TIMEOUT_S = 180


def documents() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def doc_id(p: Path) -> str:
    return str(p.relative_to(ROOT))


# ---- extraction ---------------------------------------------------------------------------

@dataclass
class Command:
    doc: str
    line: int    # 1-based line of the command's first physical line
    text: str    # the joined command line, comments removed
    argv: list   # the words of one simple command (env assignments removed)
    env: dict    # the environment assignments before it

    def where(self) -> str:
        return f"{self.doc}:{self.line}: {self.text}"


def shell_blocks(markdown: str) -> list[tuple[str, int, list[str]]]:
    """(language, line number of the block's first content line, lines) of every fenced block."""
    blocks, lines = [], markdown.splitlines()
    i = 0
    while i < len(lines):
        m = re.match(r"^\s*(`{3,}|~{3,})\s*([\w+-]*)", lines[i])
        if not m:
            i += 1
            continue
        fence, lang = m.group(1), m.group(2).lower()
        body, j = [], i + 1
        while j < len(lines) and not re.match(r"^\s*" + re.escape(fence[0]) + "{%d,}\\s*$" % len(fence), lines[j]):
            body.append(lines[j])
            j += 1
        blocks.append((lang, i + 2, body))
        i = j + 1
    return [b for b in blocks if b[0] in SHELL_LANGS]


def strip_comment(line: str) -> str:
    """The line without a shell comment: a `#` that starts a word outside quotes, to the end."""
    quote = None
    for k, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
            elif ch == "\\" and quote == '"':
                continue
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (k == 0 or line[k - 1].isspace()):
            return line[:k]
    return line


def command_lines(lang: str, first_line: int, body: list[str]) -> list[tuple[int, str]]:
    """(line number, joined text) of each command line of one block."""
    out, pending, start = [], "", 0
    for k, raw in enumerate(body):
        line = raw.rstrip()
        if not pending:
            if lang == "console":
                stripped = line.lstrip()
                if not stripped.startswith("$ "):
                    continue  # output, not a command
                line = stripped[2:]
            start = first_line + k
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        text = strip_comment(pending + line).strip()
        pending = ""
        if text:
            out.append((start, text))
    if pending.strip():
        out.append((start, strip_comment(pending).strip()))
    return out


def split_command(text: str) -> list[list[str]]:
    """The simple commands of one line, split at && || ; | (redirections are refused)."""
    lexer = shlex.shlex(text, posix=True, punctuation_chars=";&|<>()")
    lexer.whitespace_split = True
    lexer.commenters = ""
    words = list(lexer)
    for w in words:
        if w and set(w) <= set("<>&") and w not in OPERATORS:
            raise ValueError(f"redirection '{w}' in a documented command; show the command alone")
        if w in ("(", ")"):
            raise ValueError("subshells in a documented command; show the commands one by one")
    parts, cur = [], []
    for w in words:
        if w in OPERATORS:
            if cur:
                parts.append(cur)
            cur = []
        else:
            cur.append(w)
    if cur:
        parts.append(cur)
    return parts


def doc_commands(path: Path) -> list[Command]:
    return commands_in(path.read_text(), doc_id(path))


def commands_in(markdown: str, name: str) -> list[Command]:
    cmds = []
    for lang, first, body in shell_blocks(markdown):
        for line, text in command_lines(lang, first, body):
            try:
                parts = split_command(text)
            except ValueError as e:
                cmds.append(Command(name, line, text, ["<unparsable>", str(e)], {}))
                continue
            for words in parts:
                env = {}
                while words and ENV_ASSIGNMENT.match(words[0]):
                    k, v = words.pop(0).split("=", 1)
                    env[k] = v
                if words:
                    cmds.append(Command(name, line, text, words, env))
    return cmds


def kind(cmd: Command) -> str:
    prog = cmd.argv[0]
    if prog in RESTIR_NAMES:
        return "restir"
    if prog in RESTIR_TESTS_NAMES:
        return "restir_tests"
    if prog in STUDY_NAMES:
        return "study"
    if prog in VIEW_NAMES:
        return "view"
    if prog in PYTHON_NAMES:
        return "python"
    if prog in KNOWN_HARMLESS:
        return "harmless"
    if "/" in prog and not prog.startswith("/") and (prog.startswith("./scripts/") or prog.startswith("scripts/")):
        return "script"
    return "unknown"


# ---- checks without the renderer ------------------------------------------------------------

def check_script(cmd: Command) -> str | None:
    p = ROOT / cmd.argv[0]
    if not p.is_file():
        return f"{cmd.where()}\n  script {cmd.argv[0]} does not exist"
    if not os.access(p, os.X_OK):
        return f"{cmd.where()}\n  script {cmd.argv[0]} is not executable"
    return None


def check_python(cmd: Command) -> str | None:
    args = cmd.argv[1:]
    if args[:1] == ["-m"] and len(args) >= 2:
        if importlib.util.find_spec(args[1]) is None:
            return f"{cmd.where()}\n  module {args[1]} is not importable"
        for a in args[2:]:
            if not a.startswith("-") and "/" in a and not (ROOT / a).exists() and not a.startswith("results/"):
                return f"{cmd.where()}\n  path {a} does not exist"
        return None
    scripts = [a for a in args if not a.startswith("-")]
    if not scripts:
        return f"{cmd.where()}\n  a bare python command; show a script or -m module"
    if not (ROOT / scripts[0]).is_file():
        return f"{cmd.where()}\n  script {scripts[0]} does not exist"
    return None


def check_study(cmd: Command) -> str | None:
    from restir_study import cli, presets, runner

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            args = cli.build_parser().parse_args(cmd.argv[1:])
    except SystemExit as e:
        if e.code == 0:
            return None  # --help
        last = (err.getvalue().strip().splitlines() or ["(no message)"])[-1]
        return f"{cmd.where()}\n  restir-study does not parse it: {last}"
    try:
        scenes = cli._csv(args.scenes)
        presets.get_preset(args.preset, scenes or None)
        presets.select_variants(cli._csv(args.methods))
        runner.parse_user_sets(args.set)
        for s in scenes:
            if s not in BUILTIN_SCENES and not (ROOT / s).is_file():
                raise ValueError(f"scene {s!r} is neither a built-in scene nor a file")
        for name, v in (("--ref-spp", args.ref_spp), ("--ref-rel-err", args.ref_rel_err), ("--bias-frames", args.bias_frames)):
            if v is not None and v <= 0:
                raise ValueError(f"{name} must be positive")
    except (ValueError, runner.StudyError) as e:
        return f"{cmd.where()}\n  {e}"
    return None


def check_view(cmd: Command) -> str | None:
    """restir-view: parsed with its own parser; the scene, methods and keys checked by making the
    renderers (nothing is served)."""
    try:
        import restirlab
        from restirlab import viewer
    except ImportError as e:
        return f"{cmd.where()}\n  restirlab is not importable: {e}"
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            a = viewer.build_parser().parse_args(cmd.argv[1:])
    except SystemExit as e:
        if e.code == 0:
            return None
        last = (err.getvalue().strip().splitlines() or ["(no message)"])[-1]
        return f"{cmd.where()}\n  restir-view does not parse it: {last}"
    try:
        scene_keys, keys = viewer.split_sets(a.set)
        scene = restirlab.Scene(a.scene if a.scene in BUILTIN_SCENES else str(ROOT / a.scene), keys=scene_keys,
                                width=32, height=18)
        restirlab.Renderer(scene, a.method, keys=keys)
        if a.split:
            restirlab.Renderer(scene, a.split, keys=viewer.parse_keys(" ".join(a.split_set)))
    except restirlab.InputError as e:
        return f"{cmd.where()}\n  {e}"
    return None


def check_harmless(cmd: Command) -> str | None:
    return None


def unknown_message(cmds: list[Command]) -> str:
    names = sorted({c.argv[0] for c in cmds})
    lines = "\n".join(f"  {c.where()}" for c in cmds)
    return (f"unknown commands in the documentation: {', '.join(names)}\n{lines}\n"
            f"Use a command this test knows (restir, restir_tests, restir-study, restir-view, python, scripts/...) or add "
            f"a harmless program to KNOWN_HARMLESS in {Path(__file__).relative_to(ROOT)}.")


# ---- the tests ------------------------------------------------------------------------------

def test_extraction():
    md = "\n".join([
        "text", "```sh", "mkdir -p out  # make it", "build/restir render city \\", "    --out out/x.exr",
        "", "# a comment line", "RESTIR_X='a b' scripts/bench.sh && ls out", "```", "```json", "{\"a\": 1}", "```",
        "```console", "$ build/restir --help", "Usage: restir", "```", "```", "not a command", "```",
    ])
    cmds = commands_in(md, "probe.md")
    got = [(c.line, c.argv, c.env) for c in cmds]
    assert got == [
        (3, ["mkdir", "-p", "out"], {}),
        (4, ["build/restir", "render", "city", "--out", "out/x.exr"], {}),
        (8, ["scripts/bench.sh"], {"RESTIR_X": "a b"}),
        (8, ["ls", "out"], {}),
        (14, ["build/restir", "--help"], {}),
    ]
    assert strip_comment("a#b c # d") == "a#b c "
    assert strip_comment("echo '# not a comment' # one") == "echo '# not a comment' "
    with pytest.raises(ValueError, match="redirection"):
        split_command("build/restir --help > out.txt")


def test_documents_have_commands():
    readme = doc_commands(ROOT / "README.md")
    assert [c.argv for c in readme][:2] == [["./scripts/run.sh"], ["./scripts/test.sh"]], \
        "the README's first block must be the two commands"
    kinds = {kind(c) for c in readme}
    assert {"restir", "study", "script"} <= kinds
    assert sum(kind(c) == "restir" for c in doc_commands(ROOT / "docs" / "usage.md")) >= 8


@pytest.mark.parametrize("doc", documents(), ids=doc_id)
def test_commands_without_renderer(doc):
    """Scripts, study command lines, python commands and the allow-list."""
    checks = {"script": check_script, "python": check_python, "study": check_study, "view": check_view,
              "harmless": check_harmless}
    failures, unknown = [], []
    for cmd in doc_commands(doc):
        k = kind(cmd)
        if k == "unknown":
            unknown.append(cmd)
        elif k in checks:
            msg = checks[k](cmd)
            if msg:
                failures.append(msg)
    if unknown:
        failures.append(unknown_message(unknown))
    assert not failures, "\n".join(failures)


def _scratch(tmp: Path) -> Path:
    """A folder with the repository's top-level entries linked in (not out/ or results/)."""
    for entry in ROOT.iterdir():
        if entry.name in {"out", "results", ".git"}:
            continue
        (tmp / entry.name).symlink_to(entry)
    return tmp


def _real_files(root: Path) -> set:
    """Files under root, not following the links into the repository."""
    found = set()
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if not (Path(dirpath) / d).is_symlink()]
        found.update(str(Path(dirpath, f).relative_to(root)) for f in filenames
                     if not Path(dirpath, f).is_symlink())
    return found


def _mkdir(cmd: Command, scratch: Path) -> None:
    for a in cmd.argv[1:]:
        if a.startswith("-"):
            continue
        target = (scratch / a)
        first = Path(a).parts[0] if Path(a).parts else ""
        if Path(a).is_absolute() or ".." in Path(a).parts or (scratch / first).is_symlink():
            continue  # only folders inside the scratch folder itself
        target.mkdir(parents=True, exist_ok=True)


def _missing_out_folder(args: list, scratch: Path) -> str | None:
    """The folder of a render/reference/bench `--out` file when it does not exist (export makes its own)."""
    if not args or args[0] not in ("render", "reference", "bench"):
        return None
    out = None
    for k, a in enumerate(args):
        if a == "--out" and k + 1 < len(args):
            out = args[k + 1]
        elif a.startswith("--out="):
            out = a.split("=", 1)[1]
    if out is None:
        return None
    folder = Path(out).parent
    return None if (scratch / folder).is_dir() else str(folder)


@pytest.mark.parametrize("doc", documents(), ids=doc_id)
def test_restir_commands_dry_run(doc, tmp_path):
    """Every `restir` line with --dry-run appended exits 0 and writes nothing."""
    cmds = [c for c in doc_commands(doc) if kind(c) in ("restir", "restir_tests") or c.argv[0] == "mkdir"]
    if not any(kind(c) != "harmless" for c in cmds):
        pytest.skip("no restir commands")
    binary = restir_bin()
    if not binary.is_file():
        pytest.skip(f"renderer binary not found: {binary} (set RESTIR_BIN)")
    scratch = _scratch(tmp_path)
    failures = []
    for cmd in cmds:
        if cmd.argv[0] == "mkdir":
            _mkdir(cmd, scratch)
            continue
        env = {**os.environ, **cmd.env}
        if kind(cmd) == "restir_tests":
            tests_bin = binary.parent / "restir_tests"
            if not tests_bin.is_file():
                failures.append(f"{cmd.where()}\n  {tests_bin} not built")
                continue
            r = subprocess.run([str(tests_bin), *cmd.argv[1:], "--gtest_list_tests"], cwd=scratch, env=env,
                               capture_output=True, text=True, timeout=60)
            listed = [ln for ln in r.stdout.splitlines() if ln.startswith("  ")]
            if r.returncode != 0 or not listed:
                failures.append(f"{cmd.where()}\n  lists no test (exit {r.returncode})")
            continue
        args = cmd.argv[1:]
        informational = any(a in ("--help", "-h", "--version") for a in args)
        missing = None if informational else _missing_out_folder(args, scratch)
        if missing:
            failures.append(f"{cmd.where()}\n  the output folder {missing} does not exist at this point of the "
                            f"document (add `mkdir -p {missing}` before it)")
            continue
        argv = [str(binary), *args] + ([] if informational else ["--dry-run"])
        before = _real_files(scratch)
        try:
            r = subprocess.run(argv, cwd=scratch, env=env, capture_output=True, text=True, timeout=DRY_RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            failures.append(f"{cmd.where()}\n  did not finish within {DRY_RUN_TIMEOUT_S} s")
            continue
        output = (r.stdout + r.stderr).strip()
        if r.returncode != 0:
            failures.append(f"{cmd.where()}\n  exit {r.returncode}: {output[-800:]}")
            continue
        if not output:
            failures.append(f"{cmd.where()}\n  printed nothing (a dry run prints what it would do)")
        written = _real_files(scratch) - before
        if written:
            failures.append(f"{cmd.where()}\n  the dry run wrote {sorted(written)}")
    assert not failures, "\n".join(failures)


LINK = re.compile(r"\]\(([^)\s]+)\)")


def heading_anchors(path: Path) -> set:
    """GitHub-style anchors of a markdown file's headings."""
    anchors, in_code = set(), False
    for line in path.read_text().splitlines():
        if re.match(r"^\s*(```|~~~)", line):
            in_code = not in_code
        if in_code:
            continue
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m:
            text = re.sub(r"[^\w\- ]", "", m.group(1).lower())
            anchors.add(text.replace(" ", "-"))
    return anchors


@pytest.mark.parametrize("doc", documents(), ids=doc_id)
def test_relative_links(doc):
    failures = []
    text = re.sub(r"```.*?```", "", doc.read_text(), flags=re.S)
    for target in LINK.findall(text):
        if re.match(r"^[a-z]+:", target):
            continue  # http:, https:, mailto:
        path, _, anchor = target.partition("#")
        dest = (doc.parent / path).resolve() if path else doc
        if not dest.exists():
            failures.append(f"{doc_id(doc)}: link to {target}: {path} does not exist")
        elif anchor and dest.suffix == ".md" and anchor not in heading_anchors(dest):
            failures.append(f"{doc_id(doc)}: link to {target}: no heading #{anchor} in {path or doc.name}")
    assert not failures, "\n".join(failures)

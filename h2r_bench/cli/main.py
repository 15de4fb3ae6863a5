"""Entry point of `h2r-bench`: one small module per verb, each with `register(subparsers)`.

Heavy imports (torch, lerobot, robosuite) happen inside the verbs, so `--help` is instant. Every verb's
parser is a :class:`Parser`: a mistyped option gets the verb's own usage and the nearest option
(`--limt` -> did you mean --limit?), and help texts are plain text (no reST markup).
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import re
import sys

from h2r_bench.errors import H2RError

# Verb modules under h2r_bench.cli, in the order `--help` lists them.
VERBS = (
    "splits",
    "models",
    "data",
    "run",
    "eval",
    "execute",
    "submit",
    "leaderboard",
    "synth",
    "edit_api",
    "study",
    "train",
)


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors name the nearest option of the verb they happened in."""

    argv: list[str] = []  # the command line being parsed (set by the top-level parse_args)

    def parse_args(self, args=None, namespace=None):  # type: ignore[override]
        Parser.argv = list(sys.argv[1:] if args is None else args)
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            leaf_parser(self, parsed).error(f"unrecognized arguments: {' '.join(extras)}")
        return parsed

    def error(self, message: str):  # type: ignore[override]
        missing = re.findall(r"--[\w-]+", message) if message.startswith("the following arguments are required") else []
        choice = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if choice:  # a mistyped verb or action
            near = difflib.get_close_matches(choice[1], re.findall(r"'([^']*)'", choice[2]), n=1, cutoff=0.5)
            super().error(message + (f" (did you mean {near[0]}?)" if near else ""))
        super().error(message + self.suggestions(missing))

    def suggestions(self, preferred: list[str] = ()) -> str:
        """`` (did you mean --limit?)`` for each ``--option`` on the command line that this parser does not know;
        the options an error says are missing are tried first."""
        known = [s for s in self._option_string_actions if s.startswith("--")]
        hints: dict[str, str] = {}
        for token in Parser.argv:
            option = token.split("=", 1)[0]
            if not option.startswith("--") or option in known or any(k.startswith(option) for k in known):
                continue
            near = (difflib.get_close_matches(option, preferred, n=1, cutoff=0.6)
                    or difflib.get_close_matches(option, known, n=1, cutoff=0.6))
            if near:
                hints[option] = near[0]
        return "".join(f" ({typed}: did you mean {near}?)" for typed, near in hints.items())


def leaf_parser(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """The (sub)parser of the verb ``args`` chose, e.g. the one of ``leaderboard build``."""
    while True:
        sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
        chosen = getattr(args, sub.dest, None) if sub else None
        if chosen not in (sub.choices if sub else {}):
            return parser
        parser = sub.choices[chosen]


def _plain(text: str | None) -> str | None:
    """reST markup out of a help text: ``x`` -> `x`, a literal-block ``::`` -> ``:``."""
    return None if text is None else re.sub(r"::$", ":", text.replace("``", "`"), flags=re.M)


def plain_help(parser: argparse.ArgumentParser) -> None:
    """Every description, epilog and argument help of ``parser`` and its subparsers, as plain text."""
    parser.description, parser.epilog = _plain(parser.description), _plain(parser.epilog)
    for action in parser._actions:
        action.help = _plain(action.help)
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                choice.help = _plain(choice.help)
            for sub in action.choices.values():
                plain_help(sub)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="h2r-bench",
        description="Benchmark for Human2Robot video generation: a model sees a human doing a task and "
        "generates the robot doing it in the same scene.",
        epilog="Start with `h2r-bench run --model copy-human` (runs on the embedded tiny split); "
        "submit your own videos with `h2r-bench eval` (README: Submit your model).",
    )
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="log debug messages, other packages' too (lerobot, FFmpeg)")
    subparsers = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for verb in VERBS:
        try:
            module = importlib.import_module(f"h2r_bench.cli.{verb}")
        except ModuleNotFoundError as err:
            if err.name != f"h2r_bench.cli.{verb}":
                raise
            continue
        module.register(subparsers)
    plain_help(parser)
    return parser


def console_main() -> int:
    """``h2r-bench`` and ``python -m h2r_bench.cli``: :func:`main` with the CPU kernels pinned
    (:mod:`h2r_bench.kernels`: the same numbers on every x86 machine). numpy chose its kernels when this package
    was imported, so where the pin changed anything the process starts once more, pinned (once: the new process
    finds the switches set)."""
    import os

    from h2r_bench.kernels import pin_cpu_kernels, restart_needed

    if restart_needed(pin_cpu_kernels()):
        sys.stdout.flush()
        sys.stderr.flush()
        os.execv(sys.executable, [sys.executable, "-m", "h2r_bench.cli", *sys.argv[1:]])
    return main()


def main(argv: list[str] | None = None) -> int:
    from h2r_bench import logs

    args = build_parser().parse_args(argv)
    logs.configure(verbose=args.verbose)
    try:
        return int(args.func(args) or 0)
    except H2RError as err:
        print(f"h2r-bench {args.verb}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        hint = "; rerun with --resume" if args.verb == "run" else ""
        print(f"h2r-bench {args.verb}: interrupted{hint}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

"""The Session: runs parsed statements in order against one Model.

It owns what lives longer than a command: the model (`new` replaces it), the FISH runtime,
the stack of decks being `call`ed, echo and the log, the output folder, the Ctrl-C event the
engine polls, and the closers run when the session ends. A batch run stops at the first
error; the REPL reports it and goes on. Either way a failed command leaves the model as it
was: handlers check before they change anything, and what a command may change is saved
before it runs (the balls by a journal, whose cost is what the command changed; the rest
of the model, small, by copy), at every model size.
"""
from __future__ import annotations

import copy
import math
import dataclasses
import os
import re
import signal
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from pfcpy.console import registry
from pfcpy.errors import Loc, PfcError, did_you_mean
from pfcpy.files import os_reason
from pfcpy.lang.ast import Command, FishCallLine, FishDefine
from pfcpy.model.model import Model

# Commands that never need undo: they cycle (the engine stops them at a consistent step),
# run other commands that are each protected themselves (call, FISH), or change nothing
# in the model.
NO_SNAPSHOT = frozenset({
    "cycle", "step", "solve", "call", "return", "quit", "exit", "pause", "help", "new",
    "print", "plot", "save", "config",
})
# Model fields kept by reference, never copied: histories stream to disk; the engine
# state is rebuilt from the Model after an undo (engine.invalidate), and the one handler
# that changes it (`property` bonds, engine.bonds.install) checks everything first.
UNDO_BY_REFERENCE = frozenset({"histories", "engine_state"})
PROGRESS_INTERVAL_S = 0.5   # about 2 progress updates a second
# Commands that put another model in place: refused while another command (a cycle, a
# generate filter) runs the FISH that asks for them, since that command holds the model.
REPLACES_MODEL = frozenset({"new", "restore"})


class Interrupted(PfcError):
    """Ctrl-C stopped a command or a deck; the model is at a consistent step. The user
    asked for it: shown as a place and what stopped, not as an error."""

    def __str__(self) -> str:
        return f"{self.loc}: {self.message}" if self.loc else self.message


def _make_fish(session):
    """The FISH runtime when pfcpy.fish.runtime exists (it lands separately), else None."""
    try:
        from pfcpy.fish.runtime import FishRuntime
    except ImportError:
        return None
    return FishRuntime(session)


def _read_deck(path: Path, loc: Loc | None) -> str:
    """A deck's text. Old PFC decks are often Windows-1252/Latin-1: fall back to it. Only a
    regular file is read (a device such as /dev/zero never ends)."""
    from pfcpy.files import is_regular_file
    if path.exists() and not is_regular_file(path):
        raise PfcError(f"cannot read deck '{path}': it is not a regular file (a folder, device "
                       "or pipe)", loc)
    try:
        raw = path.read_bytes()
    except OSError as e:
        # loc: a `call` in a deck (a deck named on the command line has none)
        raise PfcError(f"cannot read deck '{path}': {e.strerror or e}", loc,
                       hint="paths in `call` are relative to the calling deck" if loc is not None else None) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _parse(text: str, file: str, dialect: str = "classic"):
    """Parse a whole deck in its dialect ('classic' or 'modern', pfcpy.lang.dialect); a
    parser bug becomes a located PfcError, never a traceback."""
    if dialect == "modern":
        from pfcpy.lang.modern import parse_modern_text as parse_text
    else:
        from pfcpy.lang.parser import parse_text
    try:
        return parse_text(text, file=file)
    except PfcError:
        raise
    except RecursionError:
        raise PfcError("input nested too deeply to parse", Loc(file, 1, 1)) from None
    except Exception as e:  # a parser bug: report it at the deck, with its kind
        raise PfcError(f"internal error in the parser: {type(e).__name__}: {e}; please report",
                       Loc(file, 1, 1)) from e


_DIALECT_LINE = re.compile(r"^\s*dialect\s+(modern|classic)\s*$", re.IGNORECASE)


def _is_modern(node) -> bool:
    """A statement of the PFC 5-7 dialect (its AST is pfcpy.lang.modern's)."""
    return type(node).__module__ == "pfcpy.lang.modern"


def source_text(loc: Loc) -> str | None:
    """The source of the statement starting at loc: its line, plus the lines it continues
    onto with a trailing `&` (the part after a `;` is a comment)."""
    from pfcpy.errors import Sources
    lines = []
    number = loc.line
    while True:
        line = Sources.line(loc.file, number)
        if line is None:
            break
        lines.append(line.rstrip())
        if not line.split(";", 1)[0].rstrip().endswith("&"):
            break
        number += 1
    return "\n".join(lines) if lines else None


class Session:
    """One run: a model, its FISH state, its outputs. See the module docstring."""

    def __init__(self, out_dir=None, echo=True, interactive=False, stdout=sys.stdout):
        registry.load_all()
        self.out_dir = Path(out_dir) if out_dir is not None else Path("out")
        self.echo = bool(echo)
        self.interactive = bool(interactive)
        self.stdout = stdout
        self.interrupted = threading.Event()
        self.closers: list = []            # callables run once by close(), last added first
        self.call_stack: list[Path] = []   # resolved paths of the decks now running
        self.threads = 0                   # --threads; given to every new model
        self.device = "cpu"                # --device; given to every new model
        self.confine = None                # --confine: the folders every file must lie in
        self.quit_requested = False
        self.wait_for_enter = None         # the REPL sets it: `pause` waits on it
        self.log_path = self.out_dir / "pfcpy.log"   # `set logfile` changes it
        self.log = None                    # the open log file while `set log on`
        self._return_requested = False
        self._live_line = False            # a progress line is on the terminal, unfinished
        self._progress_last = 0.0
        self._closed = False
        self._running: list[str] = []      # the command words executing now, outermost first
        self.raise_on_interrupt = 0        # > 0: Python work (FISH, generate) that polls nothing
        self.interrupt_cause = "Ctrl-C"
        self.model = Model()
        self.model.settings.echo = self.echo
        self.parameters: dict = {}         # the deck's `; param:` values (pfcpy.params)
        self.fish = _make_fish(self)
        self.dialect = "classic"           # the console's language; a deck's own is detected
        self._deck_dialect = "classic"     # the language of the deck now running

    # ------------------------------------------------------------ output
    def _write(self, text: str, log: bool = True) -> None:
        self._end_live_line()
        try:
            self.stdout.write(text + "\n")
            self.stdout.flush()
        except (OSError, ValueError):   # a closed or broken pipe must not kill the run
            pass
        if log:
            self._log_line(text)

    def _log_line(self, text: str) -> None:
        """Append a line to the log when it is on. A write that fails (full disk, /dev/full)
        turns the log off and is an error naming the file and the OS's reason."""
        if self.log is None:
            return
        try:
            self.log.write(text + "\n")
            self.log.flush()
        except OSError as e:
            self._drop_log()
            raise PfcError(f"cannot write log file '{self.log_path}': {e.strerror or e}; "
                           "the log is off now") from None

    def _drop_log(self) -> None:
        """Forget an unwritable log: closing flushes, which fails again, so that is ignored."""
        log, self.log = self.log, None
        try:
            log.close()
        except OSError:
            pass

    def print(self, text) -> None:
        """Console output of a command (and the log, when on)."""
        self._write(str(text))

    def warn(self, text) -> None:
        self._write(f"warning: {text}")

    def report_error(self, error: PfcError, stream=None) -> None:
        """An error as the user sees it, on `stream` (default: the session's stdout), and
        in the log."""
        self._end_live_line()
        text = str(error)
        try:
            self._log_line(text)
        except PfcError as log_error:     # reported with the error, not instead of it
            text += "\n" + str(log_error)
        try:
            (stream or self.stdout).write(text + "\n")
            (stream or self.stdout).flush()
        except (OSError, ValueError):
            pass

    def _echo(self, node, show: bool = True) -> None:
        """PFC echoes each command as it runs; the log records it whatever echo says."""
        if self.log is None and not (self.echo and show):
            return
        text = source_text(node.loc)
        if text is None:
            return
        prompt = "pfcpy[5-7]> " if _is_modern(node) or self._deck_dialect == "modern" else "pfcpy> "
        shown = "\n".join(prompt + line for line in text.splitlines())
        try:
            if self.echo and show:
                self._write(shown)
            else:
                self._log_line(shown)
        except PfcError as error:
            error.loc = error.loc or node.loc
            raise

    # ------------------------------------------------------------ progress
    def _is_terminal(self) -> bool:
        try:
            return self.stdout.isatty()
        except (AttributeError, ValueError):
            return False

    def progress_due(self) -> bool:
        """Whether a progress line is due now (at most about 2 a second)."""
        now = time.monotonic()
        if now - self._progress_last < PROGRESS_INTERVAL_S:
            return False
        self._progress_last = now
        return True

    def progress(self, a, b, c=None) -> None:
        """Progress of a running `cycle`/`solve`: a live line on a terminal (carriage
        return), a plain line in the log, at most about 2 updates a second. Accepts
        (done, total, model) or (model, done, total), so either calling order works."""
        if isinstance(a, Model):
            model, done, total = a, b, c
        else:
            done, total, model = a, b, c
        now = time.monotonic()
        final = bool(total) and done >= total
        if not final and now - self._progress_last < PROGRESS_INTERVAL_S:
            return
        self._progress_last = now
        stats = getattr(model, "stats", None) or {}
        parts = [f"cycle {done}/{total}" if total else f"cycle {done}"]
        if model is not None:
            parts.append(f"step {model.step}")
            parts.append(f"time {model.time:.4g} s")
        if "max_unbal" in stats:
            parts.append(f"max unbal {stats['max_unbal']:.3g} N")
        if "ratio" in stats:
            parts.append(f"ratio {stats['ratio']:.3g}")
        self.show_progress("  ".join(parts), final)

    def show_progress(self, text: str, final: bool = False) -> None:
        """A progress line: live on a terminal (carriage return), a plain line in the log."""
        if self._is_terminal():
            self._live(text, final)
        self._log_line("progress: " + text)

    def _live(self, text: str, final: bool) -> None:
        """Rewrite the terminal's live line (carriage return); end it when final."""
        try:
            self.stdout.write("\r" + text + "\x1b[K")
            self.stdout.flush()
            self._live_line = True
        except (OSError, ValueError):
            pass
        if final:
            self._end_live_line()

    def preparing(self, seconds: float, done: bool) -> None:
        """The first run on this CPU while the engine compiles (pfcpy.engine.warmup): a
        live line with the seconds on a terminal, else a line at the start and the end."""
        head = "preparing the engine for this CPU (first run only; later runs start at once)"
        text = f"{head}: ready after {seconds:.0f} s" if done else f"{head}: {seconds:.0f} s"
        if self._is_terminal():
            self._live(text, done)
            return
        if done or seconds == 0.0:
            self._write(text, log=False)

    def _end_live_line(self) -> None:
        if self._live_line:
            self._live_line = False
            try:
                self.stdout.write("\n")
            except (OSError, ValueError):
                pass

    def cycle_hooks(self):
        """The CycleHooks for `cycle`/`solve`: FISH fishcalls before each step, history
        sampling every `set hist_rep` steps, progress, and the Ctrl-C event."""
        from pfcpy.engine.cycle import CycleHooks
        model = self.model
        values = {
            "before_step": self.fish.fishcall_hook() if self.fish is not None
            and hasattr(self.fish, "fishcall_hook") else None,
            "after_step": self.fish.after_step_hook() if self.fish is not None
            and hasattr(self.fish, "after_step_hook") else None,
            "progress": self.progress,
            "preparing": self.preparing,
            "interrupted": self.interrupted,
        }
        histories = model.histories
        # model.histories is pfcpy.output.history.Histories: `sample(model)` records one row.
        sampler = getattr(histories, "sample", None)
        if sampler is not None and hasattr(histories, "__len__") and len(histories) == 0:
            sampler = None
        if sampler is not None:
            histories.warn = self.warn          # a sample that cannot be taken says so
        values["sample"], values["sample_every"] = periodic_outputs(
            [(model.settings.hist_rep, sampler)] if sampler is not None else [], self)
        known = {f.name for f in dataclasses.fields(CycleHooks)}
        return CycleHooks(**{k: v for k, v in values.items() if k in known})

    # ------------------------------------------------------------ the model
    def new_model(self) -> None:
        """`new`: close the old model's histories, start a fresh model and FISH state."""
        self._close_histories(self.model)
        self.model = Model()
        self.model.settings.echo = self.echo
        self.model.settings.threads = self.threads
        self.model.settings.device = self.device
        self.fish = _make_fish(self)

    def define_parameters(self, values: dict) -> None:
        """The deck's parameters (pfcpy.params: `; param:` defaults, `--set` values) as
        FISH variables, now and in every FISH state that replaces this one (`new`,
        `restore`): they come from the command line, which outranks the deck."""
        self.parameters = dict(values)
        self.fish = self.fish       # the setter defines them in the present FISH state

    @property
    def fish(self):
        return self._fish

    @fish.setter
    def fish(self, runtime) -> None:
        self._fish = runtime
        if runtime is not None and self.parameters:
            runtime.variables.update(self.parameters)

    def _snapshot(self, word: str):
        """What restores the model if this command fails half-way: the model object, the
        fields the command may change (registry.CHANGES; all when not listed) as they are,
        copies of those it may change in place, and the balls' undo mark (the balls are
        journalled, never copied)."""
        model = self.model
        if word in NO_SNAPSHOT:
            return (model, None, None)
        fields = vars(model)
        may_change = registry.CHANGES.get(word)
        if may_change is None:
            saved = dict(fields)
            copied = [name for name in saved if name != "balls" and name not in UNDO_BY_REFERENCE]
        else:
            saved = {name: fields[name] for name in may_change}
            copied = [name for name in may_change if name != "balls"]
        for name in copied:
            try:
                saved[name] = copy.deepcopy(saved[name])
            except Exception:   # something that cannot be copied is kept as it is
                pass
        return (model, saved, (model.balls, model.balls.mark()))

    @staticmethod
    def _commit(snapshot) -> None:
        model, saved, mark = snapshot
        if saved is not None:
            balls, at = mark
            balls.commit(at)

    def _restore(self, snapshot) -> None:
        model, saved, mark = snapshot
        self.model = model
        if saved is not None:
            balls, at = mark
            balls.rollback(at)
            vars(model).update(saved)
            model.balls = balls
            engine = sys.modules.get("pfcpy.engine")
            if engine is not None and hasattr(engine, "invalidate"):
                try:
                    engine.invalidate(model)
                except Exception:
                    pass

    # ------------------------------------------------------------ running
    def execute(self, node) -> None:
        """Run one parsed statement. Only PfcError leaves; a failed command leaves the
        model as it was."""
        if isinstance(node, FishDefine):
            self._fish_required(node.loc, "define FISH functions").define(node)
            return
        if isinstance(node, FishCallLine):
            self._call_fish_line(node)
            return
        if _is_modern(node):
            self._execute_modern(node)
            return
        if not isinstance(node, Command):
            raise PfcError(f"cannot run a {type(node).__name__} here",
                           getattr(node, "loc", None))
        handler = registry.HANDLERS.get(node.word)
        if handler is None:
            guess = did_you_mean(node.word, registry.HANDLERS)
            raise PfcError(f"'{node.word}' is not implemented in pfcpy yet", node.loc,
                           hint=f"did you mean '{guess}'?" if guess else None)
        outer = next((word for word in self._running if word != "call"), None)
        if node.word in REPLACES_MODEL and outer is not None:
            raise PfcError(f"'{node.word}' cannot run inside '{outer}' (from a FISH function it runs): "
                           f"'{outer}' is using the model", node.loc)
        self._running.append(node.word)
        try:
            self._undone_on_failure(node.word, node.loc, lambda: handler(self, node))
        finally:
            self._running.pop()
            self._end_live_line()
        self._stop_if_interrupted(node.word, node.loc)

    def _stop_if_interrupted(self, name: str, loc) -> None:
        """A Ctrl-C that came while command `name` ran to its end (a cycle stops at a step)."""
        if self.interrupted.is_set():
            self.interrupted.clear()
            raise Interrupted(f"stopped by {self.interrupt_cause} during '{name}' at step {self.model.step}"
                              " (the model is at a consistent step)", loc)

    def _undone_on_failure(self, word: str, loc, action, name: str | None = None, dialect: str = "") -> None:
        """Run action() as command `word` at `loc`; if it raises, the model is put back as
        it was and the error leaves as a PfcError placed at `loc` where it has no place of
        its own (raised deep down, by the engine), Ctrl-C as Interrupted, anything else as
        an internal error of the command (`name`, default `word`; `dialect` follows it in
        that message)."""
        name = name or word
        snapshot = self._snapshot(word)
        try:
            action()
            self._commit(snapshot)
        except PfcError as error:
            self._restore(snapshot)
            if error.loc is None:
                error.loc = loc
            raise
        except KeyboardInterrupt:
            self._restore(snapshot)
            self.interrupted.clear()
            raise Interrupted(f"stopped by {self.interrupt_cause} during '{name}'", loc) from None
        except Exception as e:
            self._restore(snapshot)
            raise PfcError(f"internal error in '{name}'{dialect}: {type(e).__name__}: {e}; please report",
                           loc) from e

    def _execute_modern(self, node) -> None:
        """A PFC 5-7 command (pfcpy.console.modern) or inline FISH line, with the same undo
        rule as a classic command; its errors say the line was read as PFC 5-7."""
        from pfcpy.console import modern
        from pfcpy.lang.modern import InlineStatement
        if isinstance(node, InlineStatement):
            handler, word, what = modern.run_inline, "call", "inline FISH"
        else:
            handler, word, what = modern.HANDLERS[node.key], modern.CLASSIC_WORD[node.key], node.words
        try:
            self._undone_on_failure(word, node.loc, lambda: handler(self, node), name=what, dialect=" (PFC 5-7)")
        except PfcError as error:
            if "PFC 5-7" not in error.message:
                error.message += " (in a PFC 5-7 command)"
            raise
        finally:
            self._end_live_line()
        self._stop_if_interrupted(what, node.loc)

    def _fish_required(self, loc, what: str):
        if self.fish is None:
            raise PfcError(f"cannot {what}: FISH is not available in this build", loc)
        return self.fish

    def _call_fish_line(self, node: FishCallLine) -> None:
        """A line holding only a name: a FISH function call (or a misspelt command)."""
        if self.fish is None:
            guess = did_you_mean(node.name, registry.HANDLERS)
            raise PfcError(f"'{node.name}' is not a command, and FISH is not available to call it",
                           node.loc, hint=f"did you mean '{guess}'?" if guess else None)
        # A function that fails part-way leaves the model as it was (its globals stay as
        # assigned, as in PFC), unless it cycled or put another model in place: a cycle
        # stops at a consistent step and is kept, as a failed `cycle` is.
        snapshot = self._snapshot("fish")
        step = self.model.step
        try:
            self.fish.call(node.name, node.loc)
            self._commit(snapshot)
        except BaseException as failure:
            if self.model is snapshot[0] and self.model.step == step:
                self._restore(snapshot)
            else:
                self._commit(snapshot)
            if isinstance(failure, PfcError):
                if failure.loc is None:
                    failure.loc = node.loc
                raise
            if isinstance(failure, KeyboardInterrupt):
                self.interrupted.clear()
                raise Interrupted(f"stopped by {self.interrupt_cause} in FISH function '{node.name}'",
                                  node.loc) from None
            if not isinstance(failure, Exception):
                raise
            raise PfcError(f"internal error in FISH function '{node.name}': {type(failure).__name__}: "
                           f"{failure}; please report", node.loc) from failure

    def run_statements(self, statements, echo: bool = True) -> None:
        """Run statements in order until the end, `return`, `quit` or an error. `echo`
        False: do not echo these statements (the REPL: they were just typed)."""
        statements = tuple(statements)
        at = 0
        while at < len(statements):
            node = statements[at]
            if self.quit_requested:
                return
            if self.interrupted.is_set():
                self.interrupted.clear()
                raise Interrupted(f"stopped by {self.interrupt_cause}; the rest of the deck was not run", node.loc)
            run = registry.RUNS.get(node.word) if isinstance(node, Command) else None
            end = at + 1
            while run is not None and end < len(statements) and type(statements[end]) is type(node):
                end += 1
            if end - at > 1:
                self._run_of(run, statements[at:end], echo)
                at = end
                continue
            self._echo(node, show=echo)
            self.execute(node)
            if self._return_requested:
                self._return_requested = False
                return
            at += 1

    def _run_of(self, run, nodes, echo: bool) -> None:
        """Consecutive commands of one word with a registry.RUNS entry (a deck's thousands of
        `ball` lines), run as if one by one: each echoed, those before the first that fails
        applied, that one's error raised; at a cost per command of its checks alone."""
        check, apply = run
        word = nodes[0].word
        what, passed, error = check(self, nodes)
        for node in nodes[:passed + (error is not None)]:
            self._echo(node, show=echo)
        self._undone_on_failure(word, nodes[0].loc, lambda: apply(self, what))
        if error is not None:
            raise error

    def run_text(self, text: str, file: str = "<fish>", echo: bool = True, dialect: str | None = None) -> None:
        """Parse all of `text` in `dialect` (default: the console's, `self.dialect`; a syntax
        error anywhere stops it before anything runs), then run it. Only PfcError leaves.
        A line `dialect modern` or `dialect classic` switches the console's language."""
        switch = _DIALECT_LINE.match(text)
        if switch:
            from pfcpy.lang.dialect import LABELS
            self.dialect = switch.group(1).lower()
            self.print(f"commands are now read as {LABELS[self.dialect]}")
            return
        deck = _parse(text, file, dialect or self.dialect)
        self.run_statements(deck.statements, echo=echo)

    def file_places(self):
        """The folders file names are resolved against now (see pfcpy.files): the output
        folder, the running deck's folder (the working folder at the console), --confine."""
        from pfcpy.files import FilePlaces
        deck_dir = self.call_stack[-1].parent if self.call_stack else Path.cwd()
        return FilePlaces(self.out_dir, deck_dir, self.confine, self.warn)

    def resolve_file(self, name: str, loc: Loc | None = None, *, write: bool = False,
                     try_suffix: str | None = None, what: str = "file") -> Path:
        """The path a deck's file name means, by the one rule of pfcpy.files."""
        from pfcpy.files import resolve
        return resolve(name, self.file_places(), loc, write=write, try_suffix=try_suffix, what=what)

    def resolve_deck(self, name: str, loc: Loc | None = None) -> Path:
        """Where `call name` points (pfcpy.files; a name without an extension also tries
        `.dat`, as PFC does)."""
        return self.resolve_file(name, loc, try_suffix=".dat", what="deck")

    def run_file(self, path, loc: Loc | None = None, dialect: str | None = None) -> None:
        """Read, parse and run a deck; nested decks (`call`) push onto call_stack, and a
        deck already on it is a call cycle. The whole deck is parsed before it runs, in
        `dialect`, or the one its first commands are written in (pfcpy.lang.dialect)."""
        path = Path(path)
        resolved = path.resolve()
        if resolved in self.call_stack:
            chain = " -> ".join(p.name for p in self.call_stack[self.call_stack.index(resolved):])
            raise PfcError(f"call cycle: {chain} -> {path.name}", loc,
                           hint="a deck may not call itself, directly or through other decks")
        text = _read_deck(path, loc)
        if dialect is None:
            from pfcpy.lang.dialect import detect
            dialect = detect(text)
        deck = _parse(text, str(path), dialect)
        self.call_stack.append(resolved)
        outer, self._deck_dialect = self._deck_dialect, dialect
        try:
            self.run_statements(deck.statements)
        finally:
            self._deck_dialect = outer
            self.call_stack.pop()
            self._return_requested = False

    def request_return(self) -> None:
        """`return`: the deck now running ends after this command."""
        self._return_requested = True

    @contextmanager
    def catching_interrupts(self):
        """While running, Ctrl-C sets `interrupted` (the engine stops at the next chunk); a
        second Ctrl-C before it stops, or the first while Python work that polls nothing
        runs (FISH, `generate`: raise_on_interrupt), raises KeyboardInterrupt (turned into
        an error at the command). SIGTERM stops at once the same way, so the outputs are
        closed as after Ctrl-C. Only the main thread can install the handlers; elsewhere
        nothing changes."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def on_sigint(signum, frame):
            if self.interrupted.is_set() or self.raise_on_interrupt:
                raise KeyboardInterrupt
            self.interrupted.set()

        def on_sigterm(signum, frame):
            self.interrupt_cause = "SIGTERM"
            self.interrupted.set()
            raise KeyboardInterrupt

        previous = signal.signal(signal.SIGINT, on_sigint)
        previous_term = signal.signal(signal.SIGTERM, on_sigterm)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)
            signal.signal(signal.SIGTERM, previous_term)

    @contextmanager
    def polling_nothing(self):
        """Around Python work that does not poll `interrupted` (FISH, `generate`): the
        first Ctrl-C stops it at once."""
        self.raise_on_interrupt += 1
        try:
            yield
        finally:
            self.raise_on_interrupt -= 1

    # ------------------------------------------------------------ the log
    def set_log(self, on: bool, loc: Loc | None = None) -> None:
        """`set log on|off`: append every command and its output to log_path."""
        if not on:
            if self.log is not None:
                self._drop_log()     # flushed line by line: nothing is left to write
            return
        if self.log is not None:
            return
        try:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            self.log = open(self.log_path, "a", encoding="utf-8")
        except OSError as e:
            raise PfcError(f"cannot open log file '{self.log_path}': {os_reason(e, self.log_path)}", loc) from None
        # A first line, flushed now, so that an unwritable log (a full disk, /dev/full) is
        # an error at this command rather than at whichever command logs next.
        try:
            self._log_line(f"; pfcpy log, opened at step {self.model.step}")
        except PfcError as error:
            error.loc = loc
            raise

    def set_logfile(self, name: str, loc: Loc | None = None) -> None:
        """`set logfile name`: relative names go in the output folder. An open log moves
        to the new file."""
        path = self.resolve_file(name, loc, write=True, what="log file")
        was_on = self.log is not None
        if was_on:
            self.set_log(False)
        previous = self.log_path
        self.log_path = path
        if was_on:
            try:
                self.set_log(True, loc)
            except PfcError:
                self.log_path = previous
                self.set_log(True, loc)
                raise

    # ------------------------------------------------------------ the end
    def _close_histories(self, model) -> list:
        histories = getattr(model, "histories", None)
        close = getattr(histories, "close", None)
        if close is None:
            return []
        try:
            close()
        except Exception as e:
            return [e]
        return []

    def close(self) -> list:
        """Flush and close every output: histories, then the closers others registered
        (last first), then the log. Runs once; a failing closer does not stop the others.
        Returns the exceptions they raised (the caller reports them)."""
        if self._closed:
            return []
        self._closed = True
        problems = self._close_histories(self.model)
        while self.closers:
            closer = self.closers.pop()
            try:
                closer()
            except Exception as e:
                problems.append(e)
        for problem in problems:
            try:
                self.warn(f"while closing outputs: {_described(problem)}")
            except PfcError:        # the log failed too: the console still shows it
                self.warn(f"while closing outputs: {_described(problem)}")
        self.set_log(False)
        return problems

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _described(problem: BaseException) -> str:
    """A problem met while closing outputs, as the user reads it."""
    if isinstance(problem, PfcError):
        return problem.message
    if isinstance(problem, OSError):
        return f"cannot write '{problem.filename}': {problem.strerror or problem}"
    return f"{type(problem).__name__}: {problem}"


def periodic_outputs(outputs: list, session) -> tuple:
    """The engine's one periodic hook (sample, sample_every) for the outputs written every
    so many steps: the histories' (every hist_rep) and `vtk every N`'s. The hook runs
    every gcd of their periods and calls each output whose period divides the step."""
    from pfcpy.console.commands.vtk import periodic_writer
    writer = periodic_writer(session)
    outputs = [o for o in outputs + ([writer] if writer else []) if o[0] > 0]
    if not outputs:
        return None, 0
    if len(outputs) == 1:
        return outputs[0][1], outputs[0][0]

    def sample(m):
        for every, write in outputs:
            if m.step % every == 0:
                write(m)
    return sample, math.gcd(*(every for every, _ in outputs))


def default_history_file() -> Path:
    """Where the REPL keeps its command history: $PFCPY_HISTORY or ~/.pfcpy_history."""
    return Path(os.environ.get("PFCPY_HISTORY") or Path.home() / ".pfcpy_history")

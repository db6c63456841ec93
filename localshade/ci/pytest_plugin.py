"""pytest plugin: every ``[[case]]`` of a localshade suite file becomes a test item.

Registered as the ``pytest11`` entry point ``localshade``, so it is active wherever localshade is
installed (``-p no:localshade`` turns it off).  Importing it imports neither Mitsuba nor Dr.Jit;
they load when the first case *runs*.

Which suite files
-----------------
* files pytest visits whose name matches ``localshade_*.toml`` or ``*.localshade.toml``;
* ``--localshade-suite PATH`` (repeatable), collected even outside the test paths;
* the ini option ``localshade_suite`` (paths relative to the ini file), collected when pytest runs
  without positional arguments (``pytest`` alone, i.e. the ``testpaths``), so that
  ``pytest tests/test_x.py`` stays quick.

Each item is named after its case (``ci_suite.toml::exact-shadows``), carries the ``localshade``
marker, and runs :func:`localshade.ci.check.run_case`.  A failing case's message is the metric table
(case, metric, value, limit, noise floor, verdict); its current render, reference and error maps
(``local.exr``, ``reference.exr``, ``error.exr``) are written to
``<out>/<suite file stem>/<case>/``, with ``<out>`` from ``--localshade-out`` (relative to the
invocation folder), the ini option ``localshade_out``, or ``.localshade-failures``.  Violated
``warn`` limits and limits beyond the noise floor are issued as :class:`LocalshadeWarning`.

The reference cache is ``--localshade-cache DIR``, the ini option ``localshade_cache``, or
``$LOCALSHADE_CACHE`` / the user cache folder (:func:`localshade.reference.cache.cache_dir`).
"""
from __future__ import annotations

import fnmatch
import os
import warnings
from pathlib import Path

import pytest

SUITE_PATTERNS = ("localshade_*.toml", "*.localshade.toml")
DEFAULT_OUT = ".localshade-failures"
_EXPLICIT = pytest.StashKey[list]()
_SEEN = pytest.StashKey[set]()
_WHY = pytest.StashKey[str]()
_RESULTS = pytest.StashKey[dict]()      # suite path -> [CaseResult] of the cases that ran
_SUGGESTED = pytest.StashKey[list]()    # lines for the terminal summary


class LocalshadeWarning(UserWarning):
    """A case exceeded a ``warn`` limit, or a limit is beyond its noise floor."""


class CaseFailed(Exception):
    """A case exceeded a ``fail`` limit; carries the :class:`~localshade.ci.check.CaseResult`."""

    def __init__(self, result):
        super().__init__(result.name)
        self.result = result


class CaseError(Exception):
    """Bad input in a case (its scene, overrides or layers)."""


# ---- options --------------------------------------------------------------------------------

def pytest_addoption(parser):
    group = parser.getgroup("localshade", "localshade suites (error limits against Mitsuba references)")
    group.addoption("--localshade-suite", action="append", default=[], metavar="PATH",
                    help="collect this localshade suite file (repeatable), also outside the test paths")
    group.addoption("--localshade-out", default=None, metavar="DIR",
                    help=f"where failing cases write local/reference/error EXRs (default: {DEFAULT_OUT})")
    group.addoption("--localshade-cache", default=None, metavar="DIR",
                    help="reference cache folder (default: $LOCALSHADE_CACHE or ~/.cache/localshade/references)")
    group.addoption("--localshade-update-references", action="store_true",
                    help="re-render each collected case's references (staged, published when both "
                         "rendered), then run it (as `localshade check --update-references`)")
    group.addoption("--localshade-suggest-limits", default=None, metavar="OUT.toml",
                    help="after the run, write the suite with every run case's limits set from the "
                         "measured values (as `localshade check --suggest-limits`); with several suite "
                         "files, OUT-<suite stem>.toml each")
    group.addoption("--localshade-margin", type=float, default=None, metavar="M",
                    help="with --localshade-suggest-limits: margin over the measured value (default 0.05)")
    group.addoption("--localshade-noise-floor-factor", type=float, default=None, metavar="K",
                    help="with --localshade-suggest-limits: never below K x the noise floor (default 1.25)")
    parser.addini("localshade_suite", type="paths", default=[],
                  help="localshade suite files collected when pytest runs its testpaths")
    parser.addini("localshade_out", default="", help=f"folder for failing cases' EXRs (default {DEFAULT_OUT})")
    parser.addini("localshade_cache", default="", help="reference cache folder")


def pytest_configure(config):
    config.addinivalue_line("markers", "localshade: a case of a localshade suite file")
    inv = Path(config.invocation_params.dir)
    explicit = [Path(os.path.abspath(inv / p)) for p in config.getoption("localshade_suite") or []]
    source = getattr(config, "args_source", None)
    default_args = source is not None and source != pytest.Config.ArgsSource.ARGS
    if default_args:
        explicit += [Path(os.path.abspath(p)) for p in config.getini("localshade_suite")]
    config.stash[_EXPLICIT] = list(dict.fromkeys(explicit))
    config.stash[_SEEN] = set()
    config.stash[_RESULTS] = {}
    config.stash[_SUGGESTED] = []
    _check_suggest_options(config)
    config.stash[_WHY] = ("" if default_args or not config.getini("localshade_suite") else
                          "the ini option localshade_suite is not collected: positional arguments were given "
                          "(run pytest without them, or pass --localshade-suite PATH)")


def pytest_report_header(config):
    """Say which suite files are collected and why (and why the ini suites are not, when not)."""
    lines = []
    explicit = config.stash.get(_EXPLICIT, [])
    if explicit:
        lines.append("localshade suites: " + ", ".join(str(p) for p in explicit)
                     + " (--localshade-suite / ini localshade_suite), plus any "
                     + " or ".join(SUITE_PATTERNS) + " under the paths")
    else:
        lines.append("localshade suites: files named " + " or ".join(SUITE_PATTERNS) + " under the paths")
    if config.stash.get(_WHY, ""):
        lines.append("localshade: " + config.stash[_WHY])
    return lines


def _path_setting(config, name: str) -> Path | None:
    """A folder from the command line (relative to where pytest was started) or the ini file
    (relative to the rootdir), else None."""
    opt = config.getoption(name)
    if opt:
        return Path(config.invocation_params.dir) / opt
    ini = config.getini(name)
    if ini:
        return Path(config.rootpath) / ini
    return None


def _out_dir(config) -> Path:
    return _path_setting(config, "localshade_out") or Path(config.invocation_params.dir) / DEFAULT_OUT


def _cache_root(config):
    return _path_setting(config, "localshade_cache")


# ---- collection -----------------------------------------------------------------------------

def _is_suite_name(name: str) -> bool:
    return any(fnmatch.fnmatchcase(name, p) for p in SUITE_PATTERNS)


def pytest_collect_file(file_path: Path, parent):
    if file_path.suffix != ".toml":
        return None
    explicit = parent.config.stash.get(_EXPLICIT, [])
    if _is_suite_name(file_path.name) or Path(os.path.abspath(file_path)) in explicit:
        return SuiteFile.from_parent(parent, path=file_path)
    return None


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(session, config, items):
    """Collect the explicit suites pytest did not visit (before -k/-m deselect items)."""
    from _pytest.runner import collect_one_node

    for path in config.stash.get(_EXPLICIT, []):
        if path in config.stash[_SEEN]:
            continue
        node = SuiteFile.from_parent(session, path=path)
        rep = collect_one_node(node)
        config.hook.pytest_collectreport(report=rep)   # a bad suite is a collection error
        if rep.passed:
            items.extend(rep.result)


class SuiteFile(pytest.File):
    """A suite file: one :class:`CaseItem` per case."""

    def collect(self):
        from localshade.errors import InputError
        from localshade.ci.suite import load_suite
        # pytest creates a node for every file of a visited folder but collects only those the
        # arguments select: a suite counts as collected here, not in pytest_collect_file.
        self.config.stash[_SEEN].add(Path(os.path.abspath(self.path)))
        try:
            suite = load_suite(self.path)
        except InputError as exc:
            raise self.CollectError(f"localshade: {exc}") from None
        for case in suite.cases:
            yield CaseItem.from_parent(self, name=case.name, case=case)


class CaseItem(pytest.Item):
    """One case: render, compare with the cached reference, apply the limits."""

    def __init__(self, *, case, **kwargs):
        super().__init__(**kwargs)
        self.case = case
        self.result = None
        self.add_marker("localshade")

    def setup(self):
        # The case runs here: a case that cannot run (bad input, a render that raises) is then a
        # pytest *error* (JUnit <error>), as in ``localshade check``; a threshold failure a failure.
        from localshade.ci.check import run_case
        from localshade.ci.results import ERROR
        from localshade.reference.cache import ReferenceCache
        out = _out_dir(self.config) / self.path.name.removesuffix(".toml")
        cache = ReferenceCache(_cache_root(self.config))
        if self.config.getoption("localshade_update_references"):
            from localshade.ci.baselines import update_references
            from localshade.errors import InputError
            try:
                update_references([self.case], cache, missing_only=False)
            except InputError as exc:
                raise CaseError(f"InputError: {exc}") from None
        res = run_case(self.case, cache=cache, out_dir=out, images="failures")
        self.result = res
        self.config.stash[_RESULTS].setdefault(Path(os.path.abspath(self.path)), []).append(res)
        self.user_properties.append(("localshade.status", res.status))
        if res.status == ERROR:
            raise CaseError(f"{res.error_type or 'InputError'}: {res.error}")

    def runtest(self):
        from localshade.ci.results import FAIL, PASS
        from localshade.ci.table import format_case
        res = self.result
        for row in res.rows:
            self.user_properties.append((f"localshade.{row.name}", row.value))
        if res.status == PASS:          # a failure's message is the table already
            self.add_report_section("call", "localshade", format_case(res))
        line = self._line()
        for w in res.warnings:   # pointing at the suite file and the case, not at this plugin
            warnings.warn_explicit(LocalshadeWarning(f"{self.case.name}: {w}"), LocalshadeWarning,
                                   filename=str(self.path), lineno=line)
        if res.status == FAIL:
            raise CaseFailed(res)

    def _line(self) -> int:
        """The line of the suite file where this case's ``name`` is written (1 when not found)."""
        import re
        try:
            lines = Path(self.path).read_text(encoding="utf-8").splitlines()
        except OSError:
            return 1
        pat = re.compile(r"""\s*name\s*=\s*(["'])""" + re.escape(self.case.name) + r"\1")
        return next((i for i, text in enumerate(lines, 1) if pat.match(text)), 1)

    def repr_failure(self, excinfo, style=None):
        from localshade.ci.table import format_case
        if isinstance(excinfo.value, CaseFailed):
            res = excinfo.value.result
            return (f"localshade case '{res.name}' ({res.scene}) exceeded its fail limits:\n"
                    + format_case(res))
        if isinstance(excinfo.value, CaseError):
            return f"localshade: {excinfo.value}"
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self):
        return self.path, None, f"localshade case {self.case.name}"


# ---- suggested limits -------------------------------------------------------------------------

def _suggest_opts(config) -> dict:
    """The margin and noise-floor factor, defaulted and checked (``suggest.limit_options``)."""
    from localshade.ci.suggest import limit_options
    from localshade.errors import InputError
    try:
        return limit_options(config.getoption("localshade_margin"), config.getoption("localshade_noise_floor_factor"),
                             names=("--localshade-margin", "--localshade-noise-floor-factor"))
    except InputError as exc:
        raise pytest.UsageError(f"{exc.where} {exc.problem}") from None


def _check_suggest_options(config) -> None:
    """Refuse bad ``--localshade-suggest-limits`` options before anything runs (a usage error)."""
    out = config.getoption("localshade_suggest_limits", None)
    if out is None:
        for opt in ("localshade_margin", "localshade_noise_floor_factor"):
            if config.getoption(opt, None) is not None:
                raise pytest.UsageError(f"--{opt.replace('_', '-')} only makes sense with --localshade-suggest-limits")
        return
    if not str(out).endswith(".toml"):
        raise pytest.UsageError(f"--localshade-suggest-limits {out}: must end in .toml")
    _suggest_opts(config)


@pytest.hookimpl(tryfirst=True)
def pytest_sessionfinish(session, exitstatus):
    """Write the suggested suites (before the terminal summary, which lists what changed)."""
    config = session.config
    out = config.getoption("localshade_suggest_limits", None)
    results = config.stash.get(_RESULTS, {})
    if out is None or not results:
        return
    from localshade.ci.results import ERROR
    from localshade.ci.suggest import suggest_limits
    from localshade.errors import InputError
    from localshade.io.atomic import write_text
    base = Path(config.invocation_params.dir) / out
    lines = config.stash[_SUGGESTED]
    for suite, cases in results.items():
        target = base if len(results) == 1 else base.with_name(f"{base.stem}-{suite.stem}.toml")
        try:
            sug = suggest_limits(suite.read_text(encoding="utf-8"),
                                 [r for c in cases if c.status != ERROR for r in c.rows], label=str(suite),
                                 errored=[c.name for c in cases if c.status == ERROR], **_suggest_opts(config))
            write_text(target, sug.text)
        except (InputError, OSError) as exc:
            lines.append(f"localshade: suggested limits for {suite} not written: {exc}")
            session.exitstatus = pytest.ExitCode.USAGE_ERROR if exitstatus == 0 else exitstatus
            continue
        lines.append(f"wrote suggested limits {target} (from {suite.name}): {len(sug.changed)} limit(s) "
                     f"changed, {len(sug.kept)} kept")
        lines += [f"  changed {x}" for x in sug.changed] + [f"  kept    {x}" for x in sug.kept]


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    lines = config.stash.get(_SUGGESTED, [])
    if lines:
        terminalreporter.section("localshade suggested limits")
        for line in lines:
            terminalreporter.write_line(line)

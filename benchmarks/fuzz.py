"""The API fuzzed at depth from its own OpenAPI schema with schemathesis: every operation of
the real app, thousands of cases, each answer checked against the documented status codes,
content types, headers and response schemas.

    python benchmarks/fuzz.py [--cases 10000] [--seed N] [--infer-links] [--json]

The app is built as tests/service/test_openapi_fuzz.py builds it (``create_app`` on the
embedded settings, SQLite in a temporary data dir migrated by Alembic, a dispatcher that only
records what would be queued, so no worker runs and no detector is loaded), with one API key
holding every scope, sent as ``Authorization: Bearer``; the request and upload limits are off
(fuzz, not throttle). Every case runs in process through schemathesis's ASGI client (no
network).

Each operation first gets schemathesis's explicit and coverage cases (documented examples,
boundary values, wrong types, missing parameters; at most half its share), then cases drawn
by Hypothesis in both positive and negative modes; what an operation cannot use (an
operation with few distinct inputs runs out) goes to the others, until ``--cases`` cases have
run in all. Where the schema has OpenAPI links, a fifth of the cases are stateful scenarios
that follow them (``--infer-links`` adds the links schemathesis infers from the schema's
names, which the schema itself does not document); otherwise the output says it has none.
``POST /segments`` documents its multipart body (``video``, ``gps``, ``device_id``,
``recorded_at``), so schemathesis sends multipart bodies there.

Prints per operation the cases, the 5xx answers and the schema violations (cases whose answer
breaks the schema: an undocumented status code, content type or header, or a body that does
not match), a total line, and up to 20 distinct 5xx (operation, status, first line of the
body) and schema violations. An exception the app raises (a server answers it with a 500) is
a 5xx whose body is the exception. Exits 0 unless the run itself breaks.
"""

from __future__ import annotations

import argparse
import copy
import json
import logging
import math
import sys
import tempfile
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

# This folder off the path (benchmarks/calibration.py would shadow the package).
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import hypothesis  # noqa: E402
import schemathesis  # noqa: E402
from hypothesis import HealthCheck, Phase  # noqa: E402
from hypothesis.errors import HypothesisException  # noqa: E402
from schemathesis.checks import (  # noqa: E402
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)
from schemathesis.core.failures import Failure, FailureGroup  # noqa: E402
from schemathesis.generation.hypothesis.builder import (  # noqa: E402
    HypothesisTestConfig,
    HypothesisTestMode,
    create_test,
)
from sqlalchemy import update  # noqa: E402

from mapping_service.api.app import create_app  # noqa: E402
from mapping_service.contributors.keys import SCOPES, create_key  # noqa: E402
from mapping_service.core.database import engine_for, session_factory, unit_of_work  # noqa: E402
from mapping_service.core.migrations import upgrade  # noqa: E402
from mapping_service.core.settings import Settings  # noqa: E402
from mapping_service.core.tables import Contributor  # noqa: E402

#: What "conforms to the documented responses" means here (the 5xx are counted apart).
SCHEMA_CHECKS = [
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
]
STATEFUL_SHARE = 0.2
STATEFUL_STEPS = 10
LISTED = 20


class ListDispatcher:
    """Records the tasks the API would queue (no broker, no worker)."""

    def __init__(self):
        self.sent: list[tuple[str, str]] = []

    def send(self, task: str, segment_id: str) -> None:
        self.sent.append((task, segment_id))


@dataclass
class Tally:
    cases: int = 0
    server_errors: int = 0
    violations: int = 0
    statuses: Counter = field(default_factory=Counter)


@dataclass
class Run:
    """Every case's outcome, by operation."""

    app: object
    headers: dict
    key_id: int
    by_op: dict[str, Tally] = field(default_factory=lambda: defaultdict(Tally))
    errors: Counter = field(default_factory=Counter)  # (operation, status, first line)
    broken: Counter = field(default_factory=Counter)  # (operation, status, check title)
    broken_example: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def send(self, case):
        """Sends one case (counted); its answer, or None where the app raised (a server
        answers that with a 500, recorded here with the exception as its body)."""
        label = case.operation.label
        self.by_op[label].cases += 1
        try:
            return case.call(app=self.app, headers=self.headers)
        except Exception as exc:
            self.by_op[label].server_errors += 1
            first = f"the app raised {type(exc).__name__}: {str(exc).strip()}".splitlines()[0]
            self.errors[(label, 500, first[:300])] += 1
            return None
        finally:
            if case.operation.method.lower() == "delete" and "{contributor_id}" in case.path:
                self._keep_key()

    def case(self, case) -> None:
        response = self.send(case)
        if response is not None:
            self.answer(case, response)

    def answer(self, case, response) -> None:
        label = case.operation.label
        tally = self.by_op[label]
        status = response.status_code
        tally.statuses[status] += 1
        if status >= 500:
            tally.server_errors += 1
            text = response.text or ""
            first = text.strip().splitlines()[0] if text.strip() else "(empty body)"
            self.errors[(label, status, first[:300])] += 1
        try:
            case.validate_response(response, checks=SCHEMA_CHECKS, headers=self.headers)
        except FailureGroup as group:
            self._violation(label, status, list(group.exceptions))
        except Failure as failure:
            self._violation(label, status, [failure])

    def _violation(self, label: str, status: int, failures: list) -> None:
        self.by_op[label].violations += 1
        for f in failures:
            key = (label, status, getattr(f, "title", type(f).__name__))
            self.broken[key] += 1
            message = (getattr(f, "message", "") or str(f)).strip()
            self.broken_example.setdefault(key, message.splitlines()[0][:300] if message else "")

    def _keep_key(self) -> None:
        """The fuzzer may revoke its own key (``DELETE /admin/keys/{id}``): it is restored."""
        sessions = self.app.state.lanemap.sessions
        with unit_of_work(sessions) as s:
            s.execute(
                update(Contributor).where(Contributor.id == self.key_id).values(revoked_at=None)
            )


def build(data_dir: Path) -> Run:
    settings = Settings(
        data_dir=data_dir, key_requests_per_minute=0, key_daily_upload_bytes=0, _env_file=None
    )
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    upgrade(settings.resolved_database_url)
    with unit_of_work(session_factory(engine_for(settings.resolved_database_url))) as s:
        new = create_key(s, "fuzz", SCOPES)
    app = create_app(settings, dispatcher=ListDispatcher())
    return Run(app, {"Authorization": f"Bearer {new.key}"}, new.contributor_id)


def count_links(doc: dict) -> int:
    return sum(
        len(answer.get("links") or {})
        for item in doc.get("paths", {}).values()
        for op in item.values()
        if isinstance(op, dict)
        for answer in op.get("responses", {}).values()
    )


def load_schema(run: Run, infer_links: bool):
    doc = copy.deepcopy(run.app.openapi())
    links = count_links(doc)
    schema = schemathesis.openapi.from_dict(doc)
    if not infer_links:
        schema.config.phases.stateful.inference.algorithms = []
        if links:
            run.notes.append(f"stateful: the schema's {links} links")
        else:
            run.notes.append(
                "the schema has no links: no stateful testing (--infer-links follows the links "
                "schemathesis infers from the schema instead)"
            )
        return schema, links
    inferred = schema.analysis.inject_links()
    run.notes.append(
        f"stateful: the schema's {links} links and {inferred} that schemathesis inferred "
        "(--infer-links; the schema does not document them)"
    )
    return schema, links + inferred


def _settings(max_examples: int, phases) -> hypothesis.settings:
    return hypothesis.settings(
        max_examples=max(1, max_examples),
        deadline=None,
        database=None,
        derandomize=False,
        phases=phases,
        suppress_health_check=list(HealthCheck),
        verbosity=hypothesis.Verbosity.quiet,
    )


def run_operation(run: Run, schema, op, modes, phases, max_examples, cap, seed) -> int:
    """Runs one Hypothesis test of ``op``; the number of cases it sent."""
    label = op.label
    start = run.by_op[label].cases

    def test(case):
        if run.by_op[label].cases - start < cap:
            run.case(case)

    config = HypothesisTestConfig(
        project=schema.config, modes=modes, settings=_settings(max_examples, phases), seed=seed
    )
    try:
        create_test(operation=op, test_func=test, config=config)()
    except HypothesisException as exc:  # e.g. nothing valid to draw: the operation is done
        run.notes.append(f"{label}: {type(exc).__name__}: {str(exc).splitlines()[0][:200]}")
    return run.by_op[label].cases - start


def stateless(run: Run, schema, ops, budget: int, seed) -> None:
    share = math.ceil(budget / len(ops))
    explicit = [HypothesisTestMode.EXAMPLES, HypothesisTestMode.COVERAGE]
    for op in ops:
        run.by_op[op.label]  # every operation gets a row, in the schema's order
        run_operation(run, schema, op, explicit, [Phase.explicit], 1, max(1, share // 2), seed)
    open_ops = list(ops)
    for round_ in range(8):  # drawn cases; leftovers go to the operations that used theirs
        done = sum(run.by_op[op.label].cases for op in ops)
        if done >= budget or not open_ops:
            break
        if round_ == 0:
            want = {op.label: max(0, share - run.by_op[op.label].cases) for op in open_ops}
        else:
            each = math.ceil((budget - done) / len(open_ops))
            want = {op.label: each for op in open_ops}
        still = []
        for op in open_ops:
            n = want[op.label]
            if n <= 0:
                still.append(op)
                continue
            got = run_operation(
                run,
                schema,
                op,
                [HypothesisTestMode.FUZZING],
                [Phase.generate],
                n,
                n,
                None if seed is None else seed + round_,
            )
            if got >= n:  # ran out of neither inputs nor tries: may take more
                still.append(op)
        open_ops = still
    done = sum(run.by_op[op.label].cases for op in ops)
    if done < budget:
        run.notes.append(f"{done} stateless cases of {budget}: the operations ran out of inputs")


def stateful(run: Run, schema, budget: int) -> int:
    """Scenarios along the links, ``STATEFUL_STEPS`` calls at most each; the calls made."""
    machine = schema.as_state_machine()

    class Counted(machine):
        def call(self, case, **kwargs):
            response = run.send(case)
            hypothesis.assume(response is not None)  # no answer to follow links from
            return response

        def validate_response(self, response, case, additional_checks=None, **kwargs):
            run.answer(case, response)

    def total() -> int:
        return sum(t.cases for t in run.by_op.values())

    start = total()
    for _ in range(50):
        left = budget - (total() - start)
        if left <= 0:
            break
        before = total()
        settings = hypothesis.settings(
            _settings(max(1, left // STATEFUL_STEPS), [Phase.generate]),
            stateful_step_count=STATEFUL_STEPS,
        )
        try:
            Counted.run(settings=settings)
        except (HypothesisException, FailureGroup, Failure) as exc:
            run.notes.append(f"stateful run stopped: {type(exc).__name__}: {str(exc)[:200]}")
            break
        if total() == before:
            break
    return total() - start


def report(run: Run, wall_s: float, links: int) -> dict:
    ops = [
        {
            "operation": label,
            "cases": t.cases,
            "5xx": t.server_errors,
            "schema_violations": t.violations,
            "statuses": {str(k): n for k, n in sorted(t.statuses.items())},
        }
        for label, t in run.by_op.items()
    ]
    return {
        "operations": ops,
        "total": {
            "cases": sum(o["cases"] for o in ops),
            "5xx": sum(o["5xx"] for o in ops),
            "schema_violations": sum(o["schema_violations"] for o in ops),
        },
        "links": links,
        "seconds": round(wall_s, 1),
        "server_errors": [
            {"operation": op, "status": status, "body": body, "count": n}
            for (op, status, body), n in run.errors.most_common()
        ],
        "violations": [
            {
                "operation": op,
                "status": status,
                "check": title,
                "count": n,
                "example": run.broken_example[(op, status, title)],
            }
            for (op, status, title), n in run.broken.most_common()
        ],
        "notes": run.notes,
        "schemathesis": schemathesis.SCHEMATHESIS_VERSION,
    }


def print_table(out: dict) -> None:
    t = out["total"]
    print(
        f"\nschemathesis {out['schemathesis']}: {t['cases']} cases over "
        f"{len(out['operations'])} operations in {out['seconds']:.0f} s\n"
    )
    print("| operation | cases | 5xx | schema violations |")
    print("|---|---|---|---|")
    for o in out["operations"]:
        print(f"| {o['operation']} | {o['cases']} | {o['5xx']} | {o['schema_violations']} |")
    print(f"| **total** | **{t['cases']}** | **{t['5xx']}** | **{t['schema_violations']}** |")
    for note in out["notes"]:
        print(f"\nnote: {note}")
    _listing("5xx", out["server_errors"], "{operation} -> {status} (x{count}): {body}")
    _listing(
        "schema violations", out["violations"],
        "{operation} -> {status}: {check} (x{count}): {example}",
    )  # fmt: skip


def _listing(what: str, rows: list[dict], line: str) -> None:
    more = f" (the first {LISTED}):" if len(rows) > LISTED else ":" if rows else "."
    print(f"\n{len(rows)} distinct {what}{more}")
    for row in rows[:LISTED]:
        print("- " + line.format(**row))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=10_000, help="in all, over every operation")
    ap.add_argument("--seed", type=int, default=None, help="Hypothesis's seed (default: random)")
    ap.add_argument(
        "--infer-links",
        action="store_true",
        help="stateful testing also along the links schemathesis infers",
    )
    ap.add_argument("--json", action="store_true", help="print one JSON object instead")
    args = ap.parse_args()
    # The app logs each fault with its traceback; the faults are counted here instead.
    logging.disable(logging.CRITICAL)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="lanemap-fuzz-") as tmp:
        run = build(Path(tmp) / "data")
        schema, links = load_schema(run, args.infer_links)
        ops = [result.ok() for result in schema.get_all_operations()]
        share = round(args.cases * STATEFUL_SHARE) if links else 0
        stateless(run, schema, ops, args.cases - share, args.seed)
        if share:
            made = stateful(run, schema, share)
            run.notes.append(f"stateful: {made} of the cases were steps of linked scenarios")
        out = report(run, time.perf_counter() - started, links)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print_table(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

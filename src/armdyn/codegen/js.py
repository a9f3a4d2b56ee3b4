"""JavaScript rules of the printer: the explorer page's closed form.

:func:`function_source` prints a :class:`~armdyn.codegen.graph.Graph` whose inputs are
the n joint values and whose outputs are M (row-major), B, C, G flat (the graph of
:func:`armdyn.codegen.closed.closed_form_graph`) as one JavaScript function expression

    function (q, w, out) { w[0] = Math.cos(q[0]); …; w[3] = w[1] * w[2]; out[4] = w[3]; }

``q`` holds the n joint values, ``w`` is a Float64Array workspace of :attr:`JsCode.rows`
numbers and ``out`` a zero-filled Float64Array of :attr:`JsCode.size` numbers, the graph's
outputs in order; outputs that are exactly 0.0 (:data:`~armdyn.codegen.graph.ZERO`) are
never written. Each operation is one statement into a workspace slot, and a slot is
reused once the last reader of its node has run (:meth:`Graph.last_uses`), so ``rows`` is
the graph's widest cut rather than its length. The text holds the names ``q``, ``w``,
``out``, the functions of :attr:`JsPrinter.FUNCTIONS` and ``Math.pow``, and numbers
printed from finite floats (``repr``, which round-trips): no name or string of any input.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from armdyn.codegen.closed import closed_form_graph
from armdyn.codegen.graph import Graph
from armdyn.codegen.printer import TextPrinter, walk


@dataclass(frozen=True)
class JsCode:
    """A generated JavaScript closed form.

    Attributes:
        n: Number of joints.
        rows: Length of the workspace ``w`` the function needs.
        size: Length of ``out``: n² + n·n(n−1)/2 + n² + n.
        source: ``function (q, w, out) {…}``, an expression (no name bound).
    """

    n: int
    rows: int
    size: int
    source: str

    def __post_init__(self) -> None:
        """Check the sizes.

        Raises:
            ValueError: ``size`` is not that of M, B, C, G of n joints, or ``rows`` < 0.
        """
        p = self.n * (self.n - 1) // 2
        if self.n < 1 or self.size != 2 * self.n * self.n + self.n * p + self.n:
            raise ValueError(f"JsCode: size {self.size} does not fit n = {self.n}")
        if self.rows < 0:
            raise ValueError(f"JsCode: {self.rows} workspace rows")


class JsPrinter(TextPrinter):
    """JavaScript statements ``w[slot] = …;`` with slots reused after a node's last use.

    Args:
        graph: The graph to be walked (its operations and last uses choose the slots).
    """

    FUNCTIONS = {
        "cos": "Math.cos",
        "sin": "Math.sin",
        "sqrt": "Math.sqrt",
        "abs": "Math.abs",
        "cosh": "Math.cosh",
        "sinh": "Math.sinh",
    }
    POWER = "Math.pow({a}, {b})"

    def __init__(self, graph: Graph) -> None:
        """Start with an empty workspace."""
        super().__init__()
        self.ops = graph.ops
        self.last = graph.last_uses()
        self.slots: dict[int, int] = {}  # node: its slot, while the node is still read
        self.free: list[int] = []
        self.rows = 0

    def input(self, k: int) -> str:
        """Return the JavaScript expression of joint ``k`` (0-based)."""
        return f"q[{k}]"

    def name(self, k: int) -> str:
        """Return the slot of node ``k``: a freed one (an argument's, read last here) or new."""
        for a in sorted(set(self.ops[k][1:])):
            if self.last[a] == k and a in self.slots:
                self.free.append(self.slots.pop(a))
        if self.free:
            slot = self.free.pop()
        else:
            slot, self.rows = self.rows, self.rows + 1
        self.slots[k] = slot
        return f"w[{slot}]"

    def statement(self, name: str, expression: str) -> str:
        """Return ``name = expression;``."""
        return f"{name} = {expression};"


def function_source(graph: Graph) -> JsCode:
    """Return ``graph`` printed as the page's ``function (q, w, out)`` (module docstring).

    Args:
        graph: Inputs the n joints; outputs M (row-major), B, C, G flat.

    Raises:
        GraphError: The graph holds a number that is not finite.
        ValueError: Its outputs are not M, B, C, G of its n inputs.
    """
    printer = JsPrinter(graph)
    values = walk(graph, printer)
    writes = [f"out[{row}] = {value};" for row, value in enumerate(values) if value is not None]
    source = "\n".join(["function (q, w, out) {", *printer.lines, *writes, "}"])
    return JsCode(n=len(graph.inputs), rows=printer.rows, size=len(graph.outputs), source=source)


def closed_form_js(robot: object, progress: Callable[[str], None] | None = None) -> JsCode:
    """Return the JavaScript closed form of ``robot`` (a :class:`~armdyn.robot.model.Robot`).

    Its numbers (parameters, gravity) are in the text; the graph is
    :func:`armdyn.codegen.closed.closed_form_graph`'s, the one every engine evaluates.
    """
    return function_source(closed_form_graph(robot, progress))


# The explorer's live task-space inertia of planar arms (armdyn.viz.explore adds it to the
# page after the page's own script, whose globals D, n, q, out, frames, mul, kinematics,
# evaluate, plain and el it reads). Λ = (J M⁻¹ Jᵀ)⁻¹ of the tip's xy task, with M the
# printed closed form's (``out``) and J the tip's Jacobian from the page's link frames:
# column j is zⱼ × (p − oⱼ) for a revolute joint (zⱼ for a prismatic one), rows D.opspace.rows
# of (vx, vy, vz, ωx, ωy, ωz) in base axes. M = L Lᵀ (Cholesky), Y = L⁻¹ Jᵀ, A = Yᵀ Y.
OPSPACE_JS = r"""
"use strict";
(() => {
  const S = D.opspace, m = S.rows.length;
  const tipLocal = Float64Array.from(S.tip), tipWorld = new Float64Array(16);
  const chain = [];
  for (let j = S.joint; j > 0; j = D.motions[j - 1].parent) chain.push(j);
  function jacobian(qv) {
    kinematics(qv);
    mul(frames[S.joint], tipLocal, tipWorld);
    const p = [tipWorld[12], tipWorld[13], tipWorld[14]];
    const J = Array.from({ length: m }, () => new Float64Array(n));
    for (const j of chain) {
      const F = frames[j], mo = D.motions[j - 1], a = mo.axis;
      const z = [0, 1, 2].map(r => F[r] * a[0] + F[4 + r] * a[1] + F[8 + r] * a[2]);
      let six = [z[0], z[1], z[2], 0, 0, 0];
      if (mo.kind === "R") {
        const r = [p[0] - F[12], p[1] - F[13], p[2] - F[14]];
        six = [z[1] * r[2] - z[2] * r[1], z[2] * r[0] - z[0] * r[2], z[0] * r[1] - z[1] * r[0],
               z[0], z[1], z[2]];
      }
      S.rows.forEach((row, i) => { J[i][mo.index] = six[row]; });
    }
    return J;
  }
  /* Λ (2 × 2, row-major) at qv from the closed form's M, or null where J M⁻¹ Jᵀ is singular */
  function lambda(qv) {
    const M = evaluate(Float64Array.from(qv), new Float64Array(D.size)), J = jacobian(qv);
    const L = new Float64Array(n * n);
    for (let i = 0; i < n; i++) for (let j = 0; j <= i; j++) {
      let s = M[i * n + j];
      for (let k = 0; k < j; k++) s -= L[i * n + k] * L[j * n + k];
      L[i * n + j] = i === j ? Math.sqrt(s) : s / L[j * n + j];
    }
    const Y = J.map(row => {
      const y = new Float64Array(n);
      for (let i = 0; i < n; i++) {
        let s = row[i];
        for (let k = 0; k < i; k++) s -= L[i * n + k] * y[k];
        y[i] = s / L[i * n + i];
      }
      return y;
    });
    const dot = (u, v) => u.reduce((s, x, i) => s + x * v[i], 0);
    const a = dot(Y[0], Y[0]), b = dot(Y[0], Y[1]), d = dot(Y[1], Y[1]);
    const t = (a + d) / 2, r = Math.hypot((a - d) / 2, b);
    const top = Math.abs(t) + r, low = Math.abs(Math.abs(t) - r);
    if (m > n || !(top > 0) || !(low >= S.singular * top)) return null;
    const det = a * d - b * b;
    return [d / det, -b / det, -b / det, a / det];
  }
  /* the panel: Λ's cells, the effective masses and the ellipse {x : xᵀ Λ⁻¹ x = 1} */
  const box = el("div", { id: "lambda-panel" });
  box.append(el("h2", { style: "font-size:14px" },
    "Task-space inertia Λ = (J M⁻¹ Jᵀ)⁻¹ of the " + S.frame + " (task " + S.task + ")"));
  const t = el("table", { "data-term": "Lambda" });
  t.append(el("caption", {}, "Λ(q) [kg]"));
  const head = el("tr");
  head.append(el("th", {}, ""));
  S.labels.forEach(h => head.append(el("th", {}, h)));
  t.append(head);
  const cells = [];
  S.labels.forEach((label, i) => {
    const tr = el("tr");
    tr.append(el("th", {}, label));
    S.labels.forEach((_, j) => {
      const name = "Lambda" + (i + 1) + (j + 1), td = el("td");
      const value = el("span", { "data-lambda": name, "data-value": "" }, "");
      td.append(el("span", { class: "name" }, name), value);
      tr.append(td);
      cells.push(value);
    });
    t.append(tr);
  });
  const NS = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(NS, "svg");
  svg.setAttribute("viewBox", "-1 -1 2 2");
  svg.setAttribute("width", "150");
  svg.setAttribute("height", "150");
  svg.setAttribute("style", "vertical-align: top; background: #fff; border: 1px solid #ddd");
  const g = document.createElementNS(NS, "g");
  g.setAttribute("transform", "scale(1,-1)");
  for (const [x2, y2] of [[0.95, 0], [0, 0.95]]) {
    const axis = document.createElementNS(NS, "line");
    axis.setAttribute("x1", "0"); axis.setAttribute("y1", "0");
    axis.setAttribute("x2", String(x2)); axis.setAttribute("y2", String(y2));
    axis.setAttribute("stroke", "#aaa"); axis.setAttribute("stroke-width", "0.01");
    g.append(axis);
  }
  const ellipse = document.createElementNS(NS, "ellipse");
  ellipse.setAttribute("fill", "rgba(31,119,180,0.15)");
  ellipse.setAttribute("stroke", "#1f77b4");
  ellipse.setAttribute("stroke-width", "0.02");
  ellipse.setAttribute("data-ellipse", "tip");
  g.append(ellipse);
  svg.append(g);
  const masses = el("div", { class: "note", "data-masses": "" }, "");
  box.append(t, svg, masses, el("div", { class: "note" },
    "the ellipse: radius √m_u along each direction u of the plane (x right, y up), "
    + "m_u = 1 / (uᵀ Λ⁻¹ u) the tip's effective mass along u [kg]"));
  document.getElementById("tables").after(box);
  function refresh() {
    const Lam = lambda(q);
    if (Lam === null) {
      cells.forEach(c => { c.textContent = "singular"; c.dataset.value = ""; });
      masses.textContent = "J M⁻¹ Jᵀ is singular here: no finite Λ";
      ellipse.setAttribute("visibility", "hidden");
      box.dataset.singular = "1";
      return;
    }
    box.dataset.singular = "0";
    Lam.forEach((x, k) => { cells[k].textContent = plain(x); cells[k].dataset.value = String(x); });
    const tr = (Lam[0] + Lam[3]) / 2, r = Math.hypot((Lam[0] - Lam[3]) / 2, Lam[1]);
    const big = tr + r, small = tr - r, angle = 0.5 * Math.atan2(2 * Lam[1], Lam[0] - Lam[3]);
    ellipse.setAttribute("rx", String(0.9));
    ellipse.setAttribute("ry", String(0.9 * Math.sqrt(small / big)));
    ellipse.setAttribute("transform", "rotate(" + (angle * 180 / Math.PI) + ")");
    ellipse.setAttribute("visibility", "visible");
    ellipse.dataset.masses = small + "," + big;
    ellipse.dataset.angle = String(angle);
    masses.textContent = "effective mass from " + plain(small) + " kg to " + plain(big) + " kg";
  }
  document.querySelectorAll("input[data-joint]").forEach(s => s.addEventListener("input", refresh));
  /* self-test against Λ from armdyn.operational_space */
  let worst = 0;
  for (const c of S.selfTest) {
    const got = lambda(c.q), scale = Math.max(...c.Lambda.map(Math.abs));
    const err = got === null ? Infinity : Math.max(...got.map((x, k) => Math.abs(x - c.Lambda[k])));
    worst = Math.max(worst, err / scale);
  }
  box.dataset.selfTest = worst <= D.tolerance ? "pass" : "fail";
  box.dataset.maxError = String(worst);
  if (!(worst <= D.tolerance)) {
    const banner = document.getElementById("banner");
    banner.textContent = "Self-test failed: the page's Λ disagrees with "
      + "armdyn.operational_space by " + worst.toExponential(3)
      + " (relative). Do not trust these numbers.";
    banner.hidden = false;
  }
  window.armdyn.lambda = qv => lambda(qv);
  refresh();
})();
"""

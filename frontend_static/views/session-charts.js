// The live session's four charts, from its iteration rows: score with its moving average,
// θ applied and θ̂ inside the safe bounds, the gradient and curvature estimates, and the
// optimizer mode.

import {
  axis,
  COLORS,
  compactValues,
  createChart,
  dataTable,
  safeBounds,
  uPlot,
  WHOLE_STEPS,
} from "../charts.js";
import { h } from "../dom.js";
import { MODE_WORDS, number, theta } from "../format.js";

// In the order of personalizer.base.MODES (their integer codes).
const MODES = ["init", "gradient", "newton", "explore", "exploit"];
export const MOVING_AVERAGE = 10;

/** A chart's figure: its title and, in plain words, what it shows; `key` names it for tests. */
export function figure(key, title, description) {
  return h(
    "figure",
    { class: "chart", dataset: { chart: key }, "aria-label": `${title}: ${description}` },
    h(
      "figcaption",
      {},
      h("span", { class: "chart-title" }, title),
      h("span", { class: "hint" }, ` ${description}`),
    ),
    h("div", { class: "chart-body" }),
  );
}

/** Mean of the last `window` scores up to each reach (discarded reaches have none). */
export function movingAverage(scores, window = MOVING_AVERAGE) {
  const out = [];
  const recent = [];
  let sum = 0;
  for (const score of scores) {
    if (score !== null && score !== undefined) {
      recent.push(score);
      sum += score;
      if (recent.length > window) sum -= recent.shift();
    }
    out.push(recent.length ? sum / recent.length : null);
  }
  return out;
}

/** θ̂ ± one standard deviation, where the personalizer reports an uncertainty. */
function band(iteration, sign) {
  const sd = iteration.uncertainty;
  return sd === null || sd === undefined ? null : iteration.theta_hat + sign * sd;
}

/** The charts of `session` (as GET /api/sessions/{id} gives it): its planned reaches set the
 * axis, its safe range the θ chart's bounds. */
export function sessionCharts(root, session) {
  const planned = session.iterations;
  const [low, high] = [session.theta_min, session.theta_max];
  const x = {
    time: false,
    range: (_u, min, max) => [1, Math.max(planned, max ?? 1, 2)],
  };
  const xAxis = axis("Reach", { size: 44, incrs: WHOLE_STEPS });
  const figures = {
    score: figure(
      "score",
      "Score of each reach",
      `higher is better: the hand ended closer to the target, sooner (0–200). Line: the mean of the last ${MOVING_AVERAGE}.`,
    ),
    theta: figure(
      "theta",
      "Synergy θ",
      `the θ each reach used, and the best θ estimated so far (thin dashes: how sure), inside the session’s safe range ${low}–${high} (red dashes)`,
    ),
    estimates: figure(
      "estimates",
      "Which way the score improves",
      "slope of the score against θ (left axis; above 0: a larger θ scores better) and its bend (right axis)",
    ),
    mode: figure("mode", "What the method did", "at each reach"),
  };
  const table = dataTable("Reaches", [
    ["Reach", (it) => String(it.index)],
    ["θ used", (it) => theta(it.theta)],
    ["Best θ so far", (it) => theta(it.theta_hat)],
    ["Score", (it) => (it.discarded ? `failed: ${it.discard_reason}` : number(it.score))],
    ["End error, cm", (it) => number(it.end_error_cm)],
    ["Reach time, s", (it) => number(it.reach_time_s, 2)],
  ]);
  root.append(...Object.values(figures), table.element);

  const charts = {
    score: createChart(figures.score, {
      scales: { x, y: { auto: true } },
      axes: [xAxis, axis("Score", { values: compactValues })],
      series: [
        { label: "Reach" },
        {
          label: "Score",
          stroke: COLORS.primary,
          fill: COLORS.primary,
          paths: () => null,
          points: { show: true, size: 7, stroke: COLORS.primary, fill: COLORS.primary },
        },
        { label: `Mean of ${MOVING_AVERAGE}`, stroke: COLORS.secondary, width: 3, spanGaps: true },
      ],
    }),
    theta: createChart(figures.theta, {
      scales: { x, y: { range: [low - 0.1, high + 0.1] } },
      axes: [xAxis, axis("θ")],
      series: [
        { label: "Reach" },
        { label: "θ used", stroke: COLORS.muted, width: 1.5 },
        { label: "Best θ so far", stroke: COLORS.primary, width: 3.5 },
        { label: "+ 1 sd", stroke: COLORS.primary, width: 1, dash: [4, 4], spanGaps: true },
        { label: "− 1 sd", stroke: COLORS.primary, width: 1, dash: [4, 4], spanGaps: true },
      ],
      hooks: { draw: [safeBounds(low, high)] },
    }),
    estimates: createChart(figures.estimates, {
      scales: { x, g: { auto: true }, c: { auto: true } },
      axes: [
        xAxis,
        axis("Slope", { scale: "g", stroke: COLORS.primary, size: 64, values: compactValues }),
        axis("Bend", {
          scale: "c",
          side: 1,
          stroke: COLORS.violet,
          grid: { show: false },
          size: 64,
          values: compactValues,
        }),
      ],
      series: [
        { label: "Reach" },
        { label: "Slope", scale: "g", stroke: COLORS.primary, width: 2.5, spanGaps: true },
        {
          label: "Bend",
          scale: "c",
          stroke: COLORS.violet,
          width: 2.5,
          dash: [6, 4],
          spanGaps: true,
        },
      ],
    }),
    mode: createChart(
      figures.mode,
      {
        scales: { x, y: { range: [-0.4, MODES.length - 0.6] } },
        axes: [
          xAxis,
          axis("", {
            size: 120,
            splits: () => MODES.map((_mode, code) => code),
            values: (_u, splits) => splits.map((v) => MODE_WORDS[MODES[v]] ?? ""),
          }),
        ],
        series: [
          { label: "Reach" },
          {
            label: "Mode",
            stroke: COLORS.teal,
            width: 3,
            paths: uPlot.paths.stepped({ align: 1 }),
            value: (_u, v) => (v === null || v === undefined ? "—" : MODE_WORDS[MODES[v]]),
          },
        ],
      },
      180,
    ),
  };
  return {
    update(iterations) {
      const index = iterations.map((it) => it.index);
      const scores = iterations.map((it) => (it.discarded ? null : it.score));
      charts.score.setData([index, scores, movingAverage(scores)]);
      charts.theta.setData([
        index,
        iterations.map((it) => it.theta),
        iterations.map((it) => it.theta_hat),
        iterations.map((it) => band(it, +1)),
        iterations.map((it) => band(it, -1)),
      ]);
      charts.estimates.setData([
        index,
        iterations.map((it) => it.gradient),
        iterations.map((it) => it.curvature),
      ]);
      charts.mode.setData([
        index,
        iterations.map((it) => (it.mode ? MODES.indexOf(it.mode) : null)),
      ]);
      table.update(iterations);
    },
    destroy() {
      for (const chart of Object.values(charts)) chart.destroy();
    },
  };
}

// The live session's four charts, from its iteration rows: score with its moving average,
// θ applied and θ̂ inside the safe bounds, the gradient and curvature estimates, and the
// optimizer mode.
//
// Each chart is made once (`scoreChart`, `thetaChart`, `estimatesChart`, `modeChart`), on
// the shared reach axis; `update` gives them and the reaches' table the rows so far.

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

/** The four figures, their titles and what each shows in words. */
function chartFigures(low, high) {
  return {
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
}

function reachesTable() {
  return dataTable("Reaches", [
    ["Reach", (it) => String(it.index)],
    ["θ used", (it) => theta(it.theta)],
    ["Best θ so far", (it) => theta(it.theta_hat)],
    ["Score", (it) => (it.discarded ? `failed: ${it.discard_reason}` : number(it.score))],
    ["End error, cm", (it) => number(it.end_error_cm)],
    ["Reach time, s", (it) => number(it.reach_time_s, 2)],
  ]);
}

/** Each reach's score as a dot, and the moving average as a line. */
function scoreChart(chartFigure, { x, xAxis }) {
  return createChart(chartFigure, {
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
  });
}

/** θ used and θ̂ ± one sd, inside the safe range's bounds. */
function thetaChart(chartFigure, { x, xAxis }, [low, high]) {
  return createChart(chartFigure, {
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
  });
}

/** The gradient (left axis) and the curvature (right axis) estimates. */
function estimatesChart(chartFigure, { x, xAxis }) {
  return createChart(chartFigure, {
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
  });
}

/** The optimizer's mode at each reach, as steps between its named levels. */
function modeChart(chartFigure, { x, xAxis }) {
  const word = (code) => MODE_WORDS[MODES[code]];
  return createChart(
    chartFigure,
    {
      scales: { x, y: { range: [-0.4, MODES.length - 0.6] } },
      axes: [
        xAxis,
        axis("", {
          size: 120,
          splits: () => MODES.map((_mode, code) => code),
          values: (_u, splits) => splits.map((v) => word(v) ?? ""),
        }),
      ],
      series: [
        { label: "Reach" },
        {
          label: "Mode",
          stroke: COLORS.teal,
          width: 3,
          paths: uPlot.paths.stepped({ align: 1 }),
          value: (_u, v) => (v === null || v === undefined ? "—" : word(v)),
        },
      ],
    },
    180,
  );
}

/** Every chart's data from the iteration rows so far. */
function chartData(iterations) {
  const index = iterations.map((it) => it.index);
  const column = (value) => iterations.map(value);
  const scores = column((it) => (it.discarded ? null : it.score));
  return {
    score: [index, scores, movingAverage(scores)],
    theta: [
      index,
      column((it) => it.theta),
      column((it) => it.theta_hat),
      column((it) => band(it, +1)),
      column((it) => band(it, -1)),
    ],
    estimates: [index, column((it) => it.gradient), column((it) => it.curvature)],
    mode: [index, column((it) => (it.mode ? MODES.indexOf(it.mode) : null))],
  };
}

/** The charts of `session` (as GET /api/sessions/{id} gives it): its planned reaches set the
 * axis, its safe range the θ chart's bounds. */
export function sessionCharts(root, session) {
  const range = [session.theta_min, session.theta_max];
  const reach = {
    x: {
      time: false,
      range: (_u, _min, max) => [1, Math.max(session.iterations, max ?? 1, 2)],
    },
    xAxis: axis("Reach", { size: 44, incrs: WHOLE_STEPS }),
  };
  const figures = chartFigures(...range);
  const table = reachesTable();
  root.append(...Object.values(figures), table.element);
  const charts = {
    score: scoreChart(figures.score, reach),
    theta: thetaChart(figures.theta, reach, range),
    estimates: estimatesChart(figures.estimates, reach),
    mode: modeChart(figures.mode, reach),
  };
  return {
    update(iterations) {
      const data = chartData(iterations);
      for (const [name, chart] of Object.entries(charts)) chart.setData(data[name]);
      table.update(iterations);
    },
    destroy() {
      for (const chart of Object.values(charts)) chart.destroy();
    },
  };
}

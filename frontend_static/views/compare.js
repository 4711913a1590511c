// A patient's sessions side by side: the best θ so far and the score over the reaches, one
// line per session (its colour and dash kept throughout), and their results with 95 %
// intervals in one table.
//
// The page is read once (the sessions and their reaches, through api.js) and built once:
// `compareFigures` and `compareCharts` draw the two charts, `reachTable` lists the reaches,
// `resultsTable` the results.

import * as api from "../api.js";
import {
  axis,
  COLORS,
  compactValues,
  createChart,
  dataTable,
  safeBounds,
  WHOLE_STEPS,
} from "../charts.js";
import { h, heading, patientCrumbs, table } from "../dom.js";
import { dateTime, number, stateWord, TASK_WORDS, theta, widestRange } from "../format.js";
import { figure, MOVING_AVERAGE, movingAverage } from "./session-charts.js";
import { reachCount, VERDICT, verdictAndDecision } from "./session-outcome.js";

/** One line style per session: colour, dash, and the dash as the results table's key shows
 * it (a CSS border style), so the lines differ without colour too. */
export const LINES = [
  [COLORS.primary, [], "solid"],
  [COLORS.secondary, [10, 5], "dashed"],
  [COLORS.violet, [3, 3], "dotted"],
  [COLORS.teal, [14, 4, 3, 4], "dashed"],
  ["#be185d", [6, 3], "dashed"],
  ["#4d7c0f", [2, 6], "dotted"],
];

/** A short stretch of the session's line, before its name in the results table. */
function lineKey([color, , border]) {
  const key = h("span", { class: "line-key", "aria-hidden": "true" });
  // a property, not a style attribute: the page's policy allows no inline style
  key.style.borderTop = `4px ${border} ${color}`;
  return key;
}

/** "Session 12 · 3 Mar 2026, 14:05 · θ 1.620, ✓ Converged" */
function legendLabel(s) {
  const outcome = s.result
    ? `θ ${theta(s.result.theta)}, ${VERDICT[s.result.verdict][0]}`
    : stateWord(s.state).toLowerCase();
  return `Session ${s.id} · ${dateTime(s.started_at ?? s.created_at)} · ${outcome}`;
}

function interval(result) {
  if (!result) return "—";
  if (result.lower === null || result.upper === null) return "none reported";
  return `${theta(result.lower)} to ${theta(result.upper)}`;
}

function problem(view, patientId, words) {
  view.append(
    h(
      "div",
      { class: "panel error", role: "alert" },
      h("h1", { class: "view-title", tabindex: "-1" }, "These sessions cannot be compared"),
      h("p", {}, words),
      h("a", { href: `#/patients/${patientId}` }, "Back to the patient"),
    ),
  );
}

/** Why these sessions cannot be compared, or null when they can. */
function refusal(ids, all, patient) {
  if (ids.length < 2 || ids.length > LINES.length) {
    return `Choose between 2 and ${LINES.length} sessions.`;
  }
  const missing = ids.filter((id) => !all.some((s) => s.id === id));
  return missing.length
    ? `Session ${missing.join(", ")} is not one of patient ${patient.code}’s sessions.`
    : null;
}

function compareFigures(low, high) {
  return {
    theta: figure(
      "compare-theta",
      "Best θ so far",
      `after each reach, one line per session, inside the safe range ${low}–${high} (red dashes)`,
    ),
    score: figure(
      "compare-score",
      "Score",
      `the mean of the last ${MOVING_AVERAGE} reaches, one line per session; higher is better: closer and faster`,
    ),
  };
}

/** The reaches as a table, session by session: the charts' numbers without the charts. */
function reachTable(sessions, reaches, longest) {
  const byReach = dataTable("Reaches, session by session", [
    ["Reach", (i) => String(i + 1)],
    ...sessions.flatMap((s, k) => [
      [`Session ${s.id}: θ used`, (i) => theta(reaches[k][i]?.theta)],
      [`Session ${s.id}: best θ`, (i) => theta(reaches[k][i]?.theta_hat)],
      [`Session ${s.id}: score`, (i) => scoreText(reaches[k][i])],
    ]),
  ]);
  byReach.update([...Array(longest).keys()].filter((i) => reaches.some((rows) => rows[i])));
  return byReach;
}

/** The two charts, one line per session in its style, the θ chart inside the safe range. */
function compareCharts(figures, sessions, [low, high], longest) {
  const x = { time: false, range: () => [1, longest] };
  const xAxis = axis("Reach", { size: 44, incrs: WHOLE_STEPS });
  // Each chart its own series (uPlot fills its defaults into them).
  const series = () => [
    { label: "Reach" },
    ...sessions.map((s, i) => ({
      label: legendLabel(s),
      stroke: LINES[i][0],
      dash: LINES[i][1],
      width: 2.5,
      spanGaps: true,
    })),
  ];
  // The legend's marks drawn like the lines (solid, dashed, dotted), not as plain squares.
  const legend = { markers: { width: 3, dash: (_u, i) => (i ? LINES[i - 1][2] : "solid") } };
  return [
    createChart(figures.theta, {
      scales: { x, y: { range: [low - 0.1, high + 0.1] } },
      axes: [xAxis, axis("θ")],
      series: series(),
      legend,
      hooks: { draw: [safeBounds(low, high)] },
    }),
    createChart(figures.score, {
      scales: { x, y: { auto: true } },
      axes: [xAxis, axis("Score", { values: compactValues })],
      series: series(),
      legend,
    }),
  ];
}

/** Each session's best θ and moving-average score by reach, padded to the longest. */
function chartData(reaches, longest) {
  const index = [...Array(longest).keys()].map((i) => i + 1);
  const padded = (rows, value) => index.map((_n, i) => (rows[i] ? value(rows[i]) : null));
  const means = reaches.map((rows) => {
    const mean = movingAverage(rows.map((it) => (it.discarded ? null : it.score)));
    return index.map((_n, i) => mean[i] ?? null);
  });
  return {
    theta: [index, ...reaches.map((rows) => padded(rows, (it) => it.theta_hat))],
    score: [index, ...means],
  };
}

export async function render(view, [patientId, list]) {
  const ids = [...new Set(list.split(",").filter(Boolean).map(Number))];
  const [patient, all] = await Promise.all([
    api.getPatient(patientId),
    api.listSessions(patientId, { archived: true }),
  ]);
  const refused = refusal(ids, all, patient);
  if (refused) return problem(view, patient.id, refused);
  const sessions = ids.map((id) => all.find((s) => s.id === id));
  const range = widestRange(sessions);
  const reaches = await Promise.all(sessions.map((s) => api.listIterations(s.id)));
  const longest = Math.max(2, ...reaches.map((rows) => rows.length));
  const figures = compareFigures(...range);
  view.append(
    patientCrumbs(patient, "Comparison"),
    h(
      "div",
      { class: "view-head" },
      heading(`Patient ${patient.code}: ${ids.length} sessions side by side`),
    ),
    h(
      "section",
      { class: "panel", "aria-labelledby": "compare-results-title" },
      h("h2", { id: "compare-results-title" }, "Results"),
      resultsTable(sessions),
    ),
    h(
      "section",
      { class: "panel charts compare-charts", "aria-label": "Charts" },
      figures.theta,
      figures.score,
      reachTable(sessions, reaches, longest).element,
    ),
  );
  const charts = compareCharts(figures, sessions, range, longest);
  const data = chartData(reaches, longest);
  charts[0].setData(data.theta);
  charts[1].setData(data.score);
  return () => {
    for (const chart of charts) chart.destroy();
  };
}

function scoreText(reach) {
  if (!reach) return "";
  return reach.discarded ? "repeated" : number(reach.score);
}

const RESULT_COLUMNS = [
  "Session",
  "Date",
  "Task",
  "Reaches",
  ["Result θ", "num"],
  "95 % interval",
  "Verdict and decision",
];

/** A session's row of the results table, after a stretch of its line. */
function resultRow(s, i) {
  return h(
    "tr",
    { dataset: { session: String(s.id) } },
    h(
      "th",
      { scope: "row", class: "nowrap" },
      lineKey(LINES[i]),
      h("a", { href: `#/sessions/${s.id}` }, `Session ${s.id}`),
    ),
    h("td", { class: "when" }, dateTime(s.started_at ?? s.created_at)),
    h("td", { class: `task ${s.task}` }, TASK_WORDS[s.task] ?? s.task),
    h("td", {}, s.result ? reachCount(s.result) : `${Math.max(0, s.iteration - 1)} so far`),
    h("td", { class: "num theta" }, s.result ? theta(s.result.theta) : "—"),
    h("td", { class: "nowrap" }, interval(s.result)),
    h("td", {}, s.result ? verdictAndDecision(s) : stateWord(s.state)),
  );
}

function resultsTable(sessions) {
  return h(
    "div",
    { class: "table-wrap" },
    table(
      "compare-results",
      "Each session's result with its 95 % interval",
      RESULT_COLUMNS,
      h("tbody", {}, sessions.map(resultRow)),
    ),
  );
}

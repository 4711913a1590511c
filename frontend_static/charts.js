// A uPlot chart that fills its figure's width, follows resizes, shows the values under the
// pointer in its legend, and tells how many points it holds (figure's data-points, for tests
// and assistive summaries); and the same numbers as a table, for those who cannot see it.

import uPlot from "./vendor/uPlot-1.6.32.esm.js";

export { uPlot };

export const COLORS = {
  text: "#1b2631",
  grid: "#d5dbe1",
  primary: "#0b4f6c",
  secondary: "#b3470d",
  muted: "#5b6670",
  bound: "#b42318",
  violet: "#6d28d9",
  teal: "#0f766e",
};

const COMPACT = new Intl.NumberFormat(undefined, {
  notation: "compact",
  maximumSignificantDigits: 3,
});

/** Tick labels that stay short for any magnitude: 0.0012, 12.5, 4.2K, 1.3M. */
export function compactValues(_u, splits) {
  return splits.map((v) => (v === null || v === undefined ? "" : COMPACT.format(v)));
}

/** Whole-number steps for an axis of reach or session numbers. */
export const WHOLE_STEPS = [1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000];

const FONT = "15px system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif";
const LABEL_FONT = "bold 15px system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif";

/** An axis with readable text; `extra` overrides (side, scale, values, size…). */
export function axis(label, extra = {}) {
  return {
    label,
    font: FONT,
    labelFont: LABEL_FONT,
    stroke: COLORS.text,
    grid: { stroke: COLORS.grid, width: 1 },
    ticks: { stroke: COLORS.grid, width: 1 },
    size: 56,
    labelSize: 26,
    ...extra,
  };
}

/** A draw hook: the safe range's bounds as red dashed lines across the plot, labelled. */
export function safeBounds(min, max) {
  return (u) => {
    const { ctx, bbox } = u;
    const ratio = window.devicePixelRatio || 1;
    ctx.save();
    ctx.strokeStyle = COLORS.bound;
    ctx.fillStyle = COLORS.bound;
    ctx.lineWidth = 2 * ratio;
    ctx.setLineDash([10 * ratio, 6 * ratio]);
    ctx.font = `bold ${13 * ratio}px system-ui, sans-serif`;
    ctx.textAlign = "right";
    ctx.textBaseline = "top";
    for (const [value, label] of [
      [max, `safe max ${max}`],
      [min, `safe min ${min}`],
    ]) {
      const y = Math.round(u.valToPos(value, "y", true));
      ctx.beginPath();
      ctx.moveTo(bbox.left, y);
      ctx.lineTo(bbox.left + bbox.width, y);
      ctx.stroke();
      ctx.fillText(label, bbox.left + bbox.width - 4 * ratio, y + 4 * ratio);
    }
    ctx.restore();
  };
}

/**
 * A chart in `figure` (an element with a .chart-body child). `options` are uPlot's, without
 * width and height. Returns {setData(data), destroy()}.
 */
export function createChart(figure, options, height = 220) {
  const body = figure.querySelector(".chart-body");
  const width = () => Math.max(280, Math.floor(body.clientWidth || figure.clientWidth || 600));
  const emptyData = options.series.map(() => []);
  const plot = new uPlot(
    // The legend shows the values under the pointer (hover values).
    { ...options, width: width(), height, legend: { live: true, ...(options.legend ?? {}) } },
    emptyData,
    body,
  );
  figure.dataset.points = "0";
  const resize = new ResizeObserver(() => {
    const w = width();
    if (Math.abs(w - plot.width) > 2) plot.setSize({ width: w, height });
  });
  resize.observe(body);
  return {
    plot,
    setData(data) {
      plot.setData(data);
      figure.dataset.points = String(data[0].length);
    },
    destroy() {
      resize.disconnect();
      plot.destroy();
    },
  };
}

/**
 * The numbers behind a chart as a table, folded under the chart: `columns` are
 * [heading, (row) → text] pairs. Returns {element, update(rows)}.
 */
export function dataTable(caption, columns) {
  const body = document.createElement("tbody");
  const table = document.createElement("table");
  table.className = "table data-table";
  const head = table.createTHead().insertRow();
  for (const [label] of columns) {
    const th = document.createElement("th");
    th.scope = "col";
    th.textContent = label;
    head.append(th);
  }
  table.createCaption().textContent = caption;
  table.append(body);
  const details = document.createElement("details");
  details.className = "data";
  const summary = document.createElement("summary");
  summary.textContent = `${caption}: the numbers as a table`;
  const wrap = document.createElement("div");
  wrap.className = "table-wrap";
  wrap.append(table);
  details.append(summary, wrap);
  return {
    element: details,
    update(rows) {
      body.replaceChildren(
        ...rows.map((row) => {
          const tr = document.createElement("tr");
          for (const [, value] of columns) tr.insertCell().textContent = value(row);
          return tr;
        }),
      );
    },
  };
}

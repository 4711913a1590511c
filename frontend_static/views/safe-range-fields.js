// The session's safe range of θ and its largest step, for the new-session form: the defaults
// and the hard limits are the server's (GET /api/safe-range), and a range or step beyond the
// usual ones is said in plain words, for the clinician to weigh before the patient reaches.

import { h } from "../dom.js";
import { field, input, numberValue } from "../forms.js";

/** The lowest and highest θ and the largest step, each calling `oninput` as it changes. */
function rangeControls(limits, oninput) {
  const theta = (value) =>
    input({
      type: "number",
      min: String(limits.hard_theta_min),
      max: String(limits.hard_theta_max),
      step: "0.05",
      value: String(value),
      oninput,
    });
  return {
    low: theta(limits.theta_min),
    high: theta(limits.theta_max),
    step: input({
      type: "number",
      min: "0.01",
      max: String(limits.hard_max_step),
      step: "0.01",
      value: String(limits.max_step),
      oninput,
    }),
  };
}

function rangeElement(limits, { low, high, step }, caution) {
  return h(
    "fieldset",
    { class: "choices safe-range" },
    h("legend", {}, "Safe range of θ"),
    h(
      "div",
      { class: "range-fields" },
      field({ name: "theta_min", label: "Lowest θ", control: low }),
      field({ name: "theta_max", label: "Highest θ", control: high }),
      h(
        "p",
        { class: "hint range-hint" },
        `Usually ${limits.theta_min} to ${limits.theta_max}; never beyond ` +
          `${limits.hard_theta_min} to ${limits.hard_theta_max}.`,
      ),
      field({
        name: "max_step",
        label: "Largest change a reach",
        control: step,
        hint: `Usually ${limits.max_step}; at most ${limits.hard_max_step}.`,
      }),
    ),
    caution,
  );
}

/** What to watch for when the range or the step goes beyond the usual ones (empty: none). */
function cautionWords(limits, { lo, hi, most }) {
  const words = [];
  if ((lo !== null && lo < limits.theta_min) || (hi !== null && hi > limits.theta_max)) {
    words.push(
      `θ values beyond the usual range ${limits.theta_min} to ${limits.theta_max} have not ` +
        "been tried on most patients. Watch the patient closely while θ is there, and " +
        "hold or stop the session if a reach looks unsafe.",
    );
  }
  if (most !== null && most > limits.max_step) {
    words.push(
      `Changes of more than ${limits.max_step} a reach are larger than usual: the elbow’s ` +
        "speed changes more from one reach to the next. Watch the patient.",
    );
  }
  return words.join(" ");
}

/** The body's theta_min, theta_max and max_step; the problems found go into `errors`. */
function readRange(limits, { lo, hi, most }, errors) {
  const inside = (v) => v !== null && v >= limits.hard_theta_min && v <= limits.hard_theta_max;
  const hard = `A θ from ${limits.hard_theta_min} to ${limits.hard_theta_max}.`;
  if (!inside(lo)) errors.set("theta_min", hard);
  if (!inside(hi)) errors.set("theta_max", hard);
  if (inside(lo) && inside(hi) && lo >= hi) {
    errors.set("theta_max", "Higher than the lowest θ.");
  }
  if (most === null || !(most > 0 && most <= limits.hard_max_step)) {
    errors.set("max_step", `More than 0 and at most ${limits.hard_max_step}.`);
  }
  return { theta_min: lo, theta_max: hi, max_step: most };
}

/** `limits` as GET /api/safe-range gives them; `onchange` runs when a value changes.
 * Returns {element, read(errors), shown()}: `read` gives the body's theta_min, theta_max and
 * max_step (the problems found go into `errors`); `shown` the range as typed, or the default
 * range while it is not a valid one. */
export function safeRangeFields(limits, onchange) {
  const caution = h("p", { class: "notice caution", role: "status", hidden: true });
  const controls = rangeControls(limits, () => {
    caution.textContent = cautionWords(limits, values());
    caution.hidden = caution.textContent === "";
    onchange();
  });
  const values = () => ({
    lo: numberValue(controls.low),
    hi: numberValue(controls.high),
    most: numberValue(controls.step),
  });
  const shown = () => {
    const { lo, hi } = values();
    const valid = lo !== null && hi !== null && lo < hi;
    return valid ? { low: lo, high: hi } : { low: limits.theta_min, high: limits.theta_max };
  };
  return {
    element: rangeElement(limits, controls, caution),
    read: (errors) => readRange(limits, values(), errors),
    shown,
  };
}

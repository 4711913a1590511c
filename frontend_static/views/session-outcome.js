// How a session ended, shown big on the live view: its result with the interval and the
// verdict in plain words, and the clinician's decision on it (accept, another θ, reject);
// and the confirmation before stopping one.

import * as api from "../api.js";
import { h, replace } from "../dom.js";
import { describe } from "../errors.js";
import { theta } from "../format.js";

/** A clinician's decision on a result (`accepted`: true, false or null), in words. */
export const DECISION_WORDS = {
  true: "accepted",
  false: "rejected",
  null: "awaiting a decision",
};

export const VERDICT = {
  converged: ["✓ Converged", "The estimate settled and its 95 % interval is narrow."],
  "not-converged": [
    "⚠ Not converged",
    "The session did not settle on a confident θ. Consider a longer session before accepting it.",
  ],
  "not-found": [
    "✗ Not found",
    "The data do not show a best θ inside what was tried. Check the task and the patient’s " +
      "set-up, then run another session.",
  ],
};

const END_WORDS = {
  planned: "the planned reaches were done",
  confident: "the result was confident, so it stopped early",
  stopped: "a clinician stopped it",
  "too-many-failed-reaches": "too many reaches failed",
};

/** An ended session's verdict, and under it the decision on its result. */
export function verdictAndDecision(session) {
  const { verdict } = session.result;
  return [
    h("span", { class: `verdict-chip ${verdict}` }, VERDICT[verdict][0]),
    h("br"),
    h(
      "span",
      { class: "hint decision-words" },
      session.state === "finished" ? DECISION_WORDS[String(session.accepted)] : "stopped early",
    ),
  ];
}

/** "150 scored, 4 repeated". */
export function reachCount(result) {
  const repeated = result.repeated_reaches ? `, ${result.repeated_reaches} repeated` : "";
  return `${result.scored_reaches} scored${repeated}`;
}

function evidence(session) {
  const result = session.result;
  const [verdict, meaning] = VERDICT[result.verdict];
  const interval =
    result.lower === null
      ? "No interval: this personalizer reports no uncertainty."
      : `95 % interval ${theta(result.lower)} – ${theta(result.upper)}`;
  return [
    h("p", { class: "personalized", id: "result-theta" }, `θ = ${theta(result.theta)}`),
    h("p", { class: "interval" }, interval),
    h("p", { class: `verdict ${result.verdict}` }, verdict),
    h("p", { class: "hint" }, `${meaning} (${result.reason})`),
    h(
      "p",
      { class: "hint reach-count" },
      `${reachCount(result)} · ended because ${END_WORDS[session.end_reason]}`,
    ),
  ];
}

/** Accept (the recommendation or a θ inside the range applied) or reject a finished result;
 * `decided` gets the session as the server returns it. */
function decision(session, decided) {
  const result = session.result;
  const [low, high] = result.applied_range ?? [null, null];
  const error = h("p", { class: "action-error", role: "alert", hidden: true });
  const inRange = low !== null && low <= result.theta && result.theta <= high;
  const acceptable = result.acceptable;
  const other = h("input", {
    type: "number",
    id: "accept-theta",
    step: "0.001",
    min: low === null ? undefined : low.toFixed(3),
    max: high === null ? undefined : high.toFixed(3),
    value: inRange ? theta(result.theta) : theta(Math.min(Math.max(result.theta, low), high)),
  });
  async function decide(call) {
    error.hidden = true;
    try {
      decided(await call());
    } catch (failure) {
      if (failure.status === 401) return;
      error.textContent = describe(failure, { thing: "session", action: "decide" });
      error.hidden = false;
    }
  }
  return h(
    "div",
    { class: "decide", role: "group", "aria-label": "Decide on the result" },
    h(
      "p",
      {},
      "Nothing changes for the patient until you decide: an accepted θ becomes their " +
        "personalized synergy and the start of their next session.",
    ),
    h(
      "div",
      { class: "actions" },
      acceptable
        ? h(
            "button",
            {
              type: "button",
              class: "button big primary",
              onclick: () => decide(() => api.acceptResult(session.id)),
            },
            `Accept θ = ${theta(result.theta)}`,
          )
        : null,
      h(
        "button",
        {
          type: "button",
          class: "button big secondary",
          onclick: () => decide(() => api.rejectResult(session.id)),
        },
        "Reject",
      ),
    ),
    low === null
      ? null
      : h(
          "div",
          { class: "accept-other" },
          h("label", { for: "accept-theta" }, `Or accept another θ (${theta(low)} to ${theta(high)})`),
          other,
          h(
            "button",
            {
              type: "button",
              class: "button secondary",
              onclick: () => decide(() => api.acceptResult(session.id, Number(other.value))),
            },
            "Accept this θ",
          ),
        ),
    error,
  );
}

const DECIDED = {
  true: (s) => `✓ Accepted: θ ${theta(s.personalized_theta)} is now the patient’s personalized synergy.`,
  false: () => "Rejected: the result stays on this session; the patient’s θ is unchanged.",
};

/** Fill `panel` for an ended `session` (finished, stopped or failed); `decided` gets the
 * session after the clinician accepts or rejects its result. */
export function showOutcome(panel, session, decided) {
  panel.className = `result panel ${session.state}`;
  if (session.state === "finished") {
    replace(
      panel,
      h("h2", {}, "Result of this session"),
      evidence(session),
      session.accepted === null
        ? decision(session, decided)
        : h(
            "p",
            { class: `decision ${session.accepted ? "accepted" : "rejected"}` },
            DECIDED[session.accepted](session),
          ),
    );
  } else if (session.state === "stopped") {
    replace(
      panel,
      h("h2", {}, "Session stopped"),
      h(
        "p",
        {},
        "It was stopped before the end, so its result cannot be accepted. The reaches done so " +
          "far are kept; what they showed:",
      ),
      session.result?.scored_reaches ? evidence(session) : null,
    );
  } else {
    replace(
      panel,
      h("h2", {}, "Session failed"),
      h(
        "p",
        {},
        "The session could not go on. The reaches done so far are kept; " +
          "start a new session to continue.",
      ),
      session.failure ? h("p", { class: "hint" }, `Technical detail: ${session.failure}`) : null,
    );
  }
}

/** A modal asking before a stop (which cannot be undone); `confirm` runs on "Stop". Escape
 * or "Keep going" closes it and changes nothing. */
export function stopDialog(confirm) {
  const keep = h("button", { type: "button", class: "button big secondary" }, "Keep going");
  const stop = h("button", { type: "button", class: "button big danger" }, "Stop the session");
  const dialog = h(
    "dialog",
    { class: "confirm", "aria-labelledby": "stop-title", "aria-describedby": "stop-text" },
    h("h2", { id: "stop-title" }, "Stop this session?"),
    h(
      "p",
      { id: "stop-text" },
      "The reaches done so far are kept, but its result cannot become the patient’s θ. " +
        "A stopped session cannot be resumed.",
    ),
    h("div", { class: "actions" }, keep, stop),
  );
  keep.addEventListener("click", () => dialog.close());
  stop.addEventListener("click", () => {
    dialog.close();
    confirm();
  });
  return dialog;
}

// How a session ended, shown big on the live view: its result with the interval and the
// verdict in plain words, and the clinician's signed decision on it (decision.js); and the
// confirmation before stopping one.

import { EndReason, SessionState, Verdict } from "../constants.js";
import { h, replace } from "../dom.js";
import { theta } from "../format.js";
import { decision, decided as decidedPanel } from "./decision.js";

/** A clinician's decision on a result (`accepted`: true, false or null), in words. */
export const DECISION_WORDS = {
  true: "accepted",
  false: "rejected",
  null: "awaiting a decision",
};

/** A session's decision in words, "accepted, then revoked" included. */
export function decisionWords(session) {
  return session.revoked_at ? "accepted, then revoked" : DECISION_WORDS[String(session.accepted)];
}

/** [chip, what it means, what to do while the result awaits a decision]. */
export const VERDICT = {
  [Verdict.converged]: ["✓ Converged", "The estimate settled and its 95 % interval is narrow.", ""],
  [Verdict.not_converged]: [
    "⚠ Not converged",
    "The session did not end on a confident θ.",
    "Consider a longer session before accepting it.",
  ],
  [Verdict.not_found]: [
    "✗ Not found",
    "The data do not show a best θ inside what was tried.",
    "Check the task and the patient’s set-up, then run another session.",
  ],
};

/** Why a session ended, in words. */
export const END_WORDS = {
  [EndReason.planned]: "the planned reaches were done",
  [EndReason.confident]: "the result was confident, so it stopped early",
  [EndReason.stopped]: "a clinician stopped it",
  [EndReason.too_many_failed_reaches]: "too many reaches failed",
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
      session.state === SessionState.finished ? decisionWords(session) : "stopped early",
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
  const [verdict, meaning, advice] = VERDICT[result.verdict];
  const undecided = session.state === SessionState.finished && session.accepted === null;
  const interval =
    result.lower === null
      ? "No interval: this personalizer reports no uncertainty."
      : `95 % interval ${theta(result.lower)} – ${theta(result.upper)}`;
  return [
    h("p", { class: "personalized", id: "result-theta" }, `θ = ${theta(result.theta)}`),
    h("p", { class: "interval" }, interval),
    h("p", { class: `verdict ${result.verdict}` }, verdict),
    h("p", { class: "hint" }, `${meaning} Why: ${result.reason}.${undecided && advice ? ` ${advice}` : ""}`),
    h(
      "p",
      { class: "hint reach-count" },
      `${reachCount(result)} · ended because ${END_WORDS[session.end_reason]}`,
    ),
  ];
}

/** Fill `panel` for an ended `session` (finished, stopped or failed); `decided` gets the
 * session after the clinician accepts or rejects its result. */
export function showOutcome(panel, session, decided) {
  panel.className = `result panel ${session.state}`;
  if (session.state === SessionState.finished) {
    replace(
      panel,
      h("h2", {}, "Result of this session"),
      evidence(session),
      session.accepted === null ? decision(session, decided) : decidedPanel(session, decided),
    );
  } else if (session.state === SessionState.stopped) {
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

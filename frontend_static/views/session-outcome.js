// How a session ended, shown big on the live view (the personalized θ and its convergence
// verdict, or why there is none), and the confirmation before stopping one.

import { h, replace } from "../dom.js";
import { theta } from "../format.js";

const VERDICT = {
  true: [
    "✓ Converged",
    "The estimate settled over the last reaches. This θ is now the patient’s personalized synergy.",
  ],
  false: [
    "⚠ Not converged",
    "The estimate was still moving at the end. This θ is recorded; consider a further session " +
      "starting from it.",
  ],
};

/** Fill `panel` for an ended `session` (finished, stopped or failed). */
export function showOutcome(panel, session) {
  panel.className = `result panel ${session.state}`;
  if (session.state === "finished") {
    const [verdict, meaning] = VERDICT[Boolean(session.converged)];
    replace(
      panel,
      h("h2", {}, "Personalized synergy"),
      h(
        "p",
        { class: "personalized", id: "personalized-theta" },
        `θ = ${theta(session.personalized_theta)}`,
      ),
      h("p", { class: `verdict ${session.converged ? "converged" : "not-converged"}` }, verdict),
      h("p", { class: "hint" }, meaning),
    );
  } else if (session.state === "stopped") {
    replace(
      panel,
      h("h2", {}, "Session stopped"),
      h(
        "p",
        {},
        "It was stopped before the end: no personalized θ was recorded. " +
          "The reaches done so far are kept.",
      ),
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
      "The reaches done so far are kept, but no personalized θ will be recorded. " +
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

// Holding θ by hand during a session: at the θ about to be applied or at a chosen one (in the
// session's safe range, reached at its step), and releasing it back to the personalizer.

import * as api from "../api.js";
import { h, replace } from "../dom.js";
import { describe } from "../errors.js";
import { theta } from "../format.js";

const LIVE = new Set(["running", "paused"]);

/** {element, show(session)}; `changed` gets the session after a hold or a release. */
export function holdPanel(sessionId, changed) {
  const element = h("div", { class: "hold", role: "group", "aria-label": "Hold θ" });
  const error = h("p", { class: "action-error", role: "alert", hidden: true });
  const chosen = h("input", {
    type: "number",
    id: "hold-theta",
    step: "0.01",
  });

  async function call(request) {
    error.hidden = true;
    try {
      changed(await request());
    } catch (failure) {
      if (failure.status === 401) return;
      error.textContent = describe(failure, { thing: "session", action: "hold" });
      error.hidden = false;
    }
  }

  function button(label, onclick, kind = "secondary") {
    return h("button", { type: "button", class: `button ${kind}`, onclick }, label);
  }

  function show(session) {
    element.hidden = !LIVE.has(session.state);
    if (element.hidden) return;
    if (session.held_theta !== null) {
      replace(
        element,
        h(
          "p",
          { class: "held", id: "held-status" },
          `θ held at ${theta(session.held_theta)} (the personalizer still learns from these reaches)`,
        ),
        button("Release θ", () => call(() => api.releaseTheta(sessionId)), "primary"),
        error,
      );
      return;
    }
    if (!chosen.value) chosen.value = theta(session.theta);
    chosen.min = String(session.theta_min);
    chosen.max = String(session.theta_max);
    replace(
      element,
      button(`Hold θ at ${theta(session.theta)}`, () => call(() => api.holdTheta(sessionId))),
      h("label", { for: "hold-theta" }, `or at (${session.theta_min} to ${session.theta_max})`),
      chosen,
      button("Hold there", () => call(() => api.holdTheta(sessionId, Number(chosen.value)))),
      h("span", { class: "hint" }, "θ moves there at most 0.1 a reach."),
      error,
    );
  }

  return { element, show };
}

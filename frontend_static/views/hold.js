// Holding θ by hand during a session: at the θ about to be applied or at a chosen one (in the
// session's safe range, reached at its step), and releasing it back to the personalizer.
//
// The panel is built once; each reach only changes its words and the values its buttons send,
// so the θ box keeps the focus and what is being typed in it. "Hold θ at X" holds X, the
// value it shows, whatever θ the server has when the click arrives.

import * as api from "../api.js";
import { LIVE_STATES } from "../constants.js";
import { h } from "../dom.js";
import { describe } from "../errors.js";
import { theta } from "../format.js";

const LIVE = new Set(LIVE_STATES);

/** {element, show(session)}; `changed` gets the session after a hold or a release. */
export function holdPanel(sessionId, changed) {
  const state = { shown: null };
  const parts = holdParts();
  const call = async (request) => {
    parts.error.hidden = true;
    try {
      changed(await request());
    } catch (failure) {
      if (failure.status === 401) return;
      parts.error.textContent = describe(failure, { thing: "session", action: "hold" });
      parts.error.hidden = false;
    }
  };
  parts.holdShown.addEventListener("click", () =>
    call(() => api.holdTheta(sessionId, state.shown)),
  );
  parts.holdChosen.addEventListener("click", () =>
    call(() => api.holdTheta(sessionId, Number(parts.chosen.value))),
  );
  parts.release.addEventListener("click", () => call(() => api.releaseTheta(sessionId)));

  function show(session) {
    parts.element.hidden = !LIVE.has(session.state);
    const held = session.held_theta !== null;
    parts.heldGroup.hidden = !held;
    parts.freeGroup.hidden = held;
    parts.heldStatus.textContent = held
      ? `θ held at ${theta(session.held_theta)} (the personalizer still learns from these reaches)`
      : "";
    state.shown = Number(theta(session.theta));
    parts.holdShown.textContent = `Hold θ at ${theta(session.theta)}`;
    parts.chosen.min = String(session.theta_min);
    parts.chosen.max = String(session.theta_max);
    parts.range.textContent = `or at (${session.theta_min} to ${session.theta_max})`;
    parts.step.textContent = `θ moves there at most ${session.max_step} a reach.`;
  }

  return { element: parts.element, show };
}

function holdParts() {
  const button = (label, kind = "secondary") =>
    h("button", { type: "button", class: `button ${kind}` }, label);
  const parts = {
    error: h("p", { class: "action-error", role: "alert", hidden: true }),
    chosen: h("input", { type: "number", id: "hold-theta", step: "0.01", inputmode: "decimal" }),
    heldStatus: h("p", { class: "held", id: "held-status" }),
    release: button("Release θ", "primary"),
    holdShown: button("Hold θ"),
    holdChosen: button("Hold there"),
    range: h("label", { for: "hold-theta" }),
    step: h("span", { class: "hint" }),
  };
  parts.heldGroup = h("div", { class: "hold-held" }, parts.heldStatus, parts.release);
  parts.freeGroup = h(
    "div",
    { class: "hold-free" },
    parts.holdShown,
    parts.range,
    parts.chosen,
    parts.holdChosen,
    parts.step,
  );
  parts.element = h(
    "div",
    { class: "hold", role: "group", "aria-label": "Hold θ" },
    parts.heldGroup,
    parts.freeGroup,
    parts.error,
  );
  return parts;
}

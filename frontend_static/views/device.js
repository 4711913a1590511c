// A connected session's device set-up: the device token (shown once) and the URL the device
// connects to. The token is handed from the new-session form to the live view in memory
// only, and forgotten once shown.

import * as api from "../api.js";
import { h, replace } from "../dom.js";
import { describe } from "../errors.js";

const fresh = new Map();

export function rememberDeviceToken(sessionId, answer) {
  fresh.set(Number(sessionId), answer);
}

export function takeDeviceToken(sessionId) {
  const answer = fresh.get(Number(sessionId)) ?? null;
  fresh.delete(Number(sessionId));
  return answer;
}

function copyable(label, value, { secret = false } = {}) {
  const control = h("input", {
    type: "text",
    readonly: true,
    value,
    class: secret ? "mono secret" : "mono",
    spellcheck: "false",
    onfocus: (event) => event.target.select(),
  });
  const id = `copy-${Math.random().toString(36).slice(2)}`;
  control.id = id;
  const copy = h("button", { type: "button", class: "button secondary" }, "Copy");
  copy.addEventListener("click", async () => {
    control.select();
    try {
      await navigator.clipboard.writeText(value);
      copy.textContent = "Copied";
    } catch {
      copy.textContent = "Selected: press Ctrl+C";
    }
  });
  return h(
    "div",
    { class: "field copy" },
    h("label", { for: id }, label),
    h("div", { class: "copy-row" }, control, copy),
  );
}

function details(sessionId, answer) {
  const ws = api.serverUrl(answer.task_url, { websocket: true });
  return [
    h(
      "p",
      { class: "notice" },
      "Copy the token into the device now: it is shown only once. The device sends it as ",
      h("code", {}, "Authorization: Bearer <token>"),
      " (or, where it cannot set headers, as the WebSocket subprotocol ",
      h("code", {}, "bearer.<token>"),
      " beside ",
      h("code", {}, "synergyfit"),
      "), never in the URL.",
    ),
    copyable("Device token", answer.token, { secret: true }),
    copyable("The device connects to (WebSocket)", ws),
    copyable(
      "Or sends reaches to (REST, POST)",
      api.serverUrl(`/api/sessions/${sessionId}/reaches`),
    ),
  ];
}

/** The panel; the live view hides it once the session has ended. */
export function devicePanel(sessionId, answer) {
  const body = h("div", { class: "device-body" });
  const error = h("p", { class: "action-error", role: "alert", hidden: true });

  function offerNewToken() {
    const confirm = h("button", { type: "button", class: "button danger" }, "Issue a new token");
    const cancel = h("button", { type: "button", class: "button secondary" }, "Cancel");
    const ask = h(
      "button",
      { type: "button", class: "button secondary" },
      "Issue a new device token…",
    );
    const question = h(
      "div",
      { class: "confirm-inline", hidden: true },
      h(
        "p",
        {},
        "A new token replaces the old one: a device connected with the old token is disconnected at once and cannot connect again.",
      ),
      h("div", { class: "actions" }, confirm, cancel),
    );
    ask.addEventListener("click", () => {
      question.hidden = false;
      ask.hidden = true;
      cancel.focus();
    });
    cancel.addEventListener("click", () => {
      question.hidden = true;
      ask.hidden = false;
      ask.focus();
    });
    confirm.addEventListener("click", async () => {
      confirm.disabled = true;
      error.hidden = true;
      try {
        replace(body, details(sessionId, await api.issueDeviceToken(sessionId)));
      } catch (failure) {
        confirm.disabled = false;
        if (failure.status === 401) return;
        error.textContent = describe(failure, { thing: "session" });
        error.hidden = false;
      }
    });
    replace(
      body,
      h(
        "p",
        {},
        "The device token was shown when this session was created. If it was lost, issue a new one.",
      ),
      ask,
      question,
    );
  }

  if (answer) replace(body, details(sessionId, answer));
  else offerNewToken();
  const panel = h(
    "section",
    { class: "panel device", "aria-labelledby": `device-title-${sessionId}` },
    h("h2", { id: `device-title-${sessionId}` }, "Connect the device"),
    body,
    error,
  );
  return panel;
}

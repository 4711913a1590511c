// The session's 3D view: viser's page for this session (the seated arm, both targets, the
// latest reach), embedded large, full screen on request; and the replay of every stored
// reach, opened in a new tab from a short-lived signed link (a tab cannot send our token).
// The viewer's key opens it for a few minutes: a minute before it expires the frame is
// opened again with a new one (viser's page reconnects with the address it was given).

import * as api from "../api.js";
import { h, replace } from "../dom.js";
import { describe } from "../errors.js";

/** viser lays its page out for a phone below 576 px, its developer panel open over the view:
 * a narrower frame is drawn this wide and scaled down to fit. */
const DESKTOP_PX = 600;

/** Fit the frame in `body`: at its own width, or at DESKTOP_PX scaled down to `body`'s. */
function fitFrame(body) {
  const frame = body.querySelector("iframe");
  if (!frame) return;
  const scale = Math.min(1, body.clientWidth / DESKTOP_PX);
  const scaled = scale < 1;
  const full = document.fullscreenElement === body;
  frame.style.width = scaled ? `${DESKTOP_PX}px` : "";
  frame.style.transform = scaled ? `scale(${scale})` : "";
  frame.style.height = scaled && full ? `${body.clientHeight / scale}px` : "";
  body.style.height = scaled && !full ? `${frame.offsetHeight * scale}px` : "";
}

/** The panel, built once: its buttons, the frame's place (`body`) and the problem line. */
function panelElements(sessionId) {
  const parts = {
    body: h("div", { class: "view3d-body" }, h("p", { class: "muted" }, "Opening the 3D view…")),
    problem: h("p", { class: "action-error", role: "alert", hidden: true }),
    fullScreen: h(
      "button",
      { type: "button", class: "button secondary small", disabled: true },
      "Full screen",
    ),
    replay: h(
      "button",
      { type: "button", class: "button secondary small" },
      "Replay every reach (new tab)",
    ),
  };
  parts.panel = h(
    "section",
    {
      class: "panel view3d",
      "aria-labelledby": `view3d-title-${sessionId}`,
      dataset: { panel: "view3d" },
    },
    h(
      "div",
      { class: "panel-head" },
      h("h2", { id: `view3d-title-${sessionId}` }, "3D view"),
      h("div", { class: "actions" }, parts.fullScreen, parts.replay),
    ),
    h(
      "p",
      { class: "hint" },
      "The patient seen from the side: red start target, blue end target (the ring is the 5 cm " +
        "finish zone), the hand’s path of the latest reach in orange. Drag to turn the view.",
    ),
    parts.body,
    parts.problem,
  );
  return parts;
}

/** The replay in a new tab, from a signed link (a tab cannot send our token). */
async function openReplay(sessionId, { replay, problem }) {
  problem.hidden = true;
  replay.disabled = true;
  try {
    const link = await api.replayLink(sessionId);
    window.open(link.url, "_blank", "noopener");
  } catch (error) {
    if (error.status === 401) return;
    problem.textContent = `The replay could not be opened. ${describe(error, { thing: "session" })}`;
    problem.hidden = false;
  } finally {
    replay.disabled = false;
  }
}

function unavailable(body, error) {
  if (error?.status === 401) return;
  replace(
    body,
    h(
      "p",
      { class: "view3d-unavailable", role: "status" },
      "3D view unavailable",
      h("span", { class: "hint" }, describe(error, { thing: "session" })),
    ),
  );
}

/** The viewer in its frame, opened again with a new key a minute before the key expires. */
async function openViewer(sessionId, parts) {
  let answer;
  try {
    answer = await api.getView(sessionId);
  } catch (error) {
    unavailable(parts.body, error);
    return;
  }
  replace(
    parts.body,
    h("iframe", {
      src: viewerAddress(answer),
      title: "3D view of the patient’s arm, the targets and the latest reach",
      class: "view3d-frame",
      allow: "fullscreen",
    }),
  );
  fitFrame(parts.body);
  parts.fullScreen.disabled = false;
  window.setTimeout(
    () => {
      if (parts.panel.isConnected) openViewer(sessionId, parts);
    },
    Math.max(answer.expires_in - 60, 30) * 1000,
  );
}

export function view3dPanel(sessionId) {
  const parts = panelElements(sessionId);
  const { body } = parts;
  parts.fullScreen.addEventListener("click", () => body.requestFullscreen?.());
  parts.replay.addEventListener("click", () => openReplay(sessionId, parts));
  const resized = new ResizeObserver(() =>
    body.isConnected ? fitFrame(body) : resized.disconnect(),
  );
  resized.observe(body);
  openViewer(sessionId, parts);
  return parts.panel;
}

/** The viser page of a view, on the host this dashboard was loaded from. */
function viewerAddress(view) {
  const secure = location.protocol === "https:";
  const origin = `${location.hostname}:${view.port}`;
  const socket = `${secure ? "wss:" : "ws:"}//${origin}${view.path}`;
  return `${secure ? "https:" : "http:"}//${origin}/?websocket=${encodeURIComponent(socket)}`;
}

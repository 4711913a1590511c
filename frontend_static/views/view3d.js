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

export function view3dPanel(sessionId) {
  const body = h(
    "div",
    { class: "view3d-body" },
    h("p", { class: "muted" }, "Opening the 3D view…"),
  );
  const problem = h("p", { class: "action-error", role: "alert", hidden: true });
  const fullScreen = h(
    "button",
    { type: "button", class: "button secondary small", disabled: true },
    "Full screen",
  );
  const replay = h(
    "button",
    { type: "button", class: "button secondary small" },
    "Replay every reach (new tab)",
  );
  const panel = h(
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
      h("div", { class: "actions" }, fullScreen, replay),
    ),
    h(
      "p",
      { class: "hint" },
      "The patient seen from the side: red start target, blue end target (the ring is the 5 cm " +
        "finish zone), the hand’s path of the latest reach in orange. Drag to turn the view.",
    ),
    body,
    problem,
  );

  fullScreen.addEventListener("click", () => body.requestFullscreen?.());
  const resized = new ResizeObserver(() =>
    body.isConnected ? fitFrame(body) : resized.disconnect(),
  );
  resized.observe(body);
  replay.addEventListener("click", async () => {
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
  });

  const open = () =>
    api
      .getView(sessionId)
      .then((answer) => {
        replace(
          body,
          h("iframe", {
            src: viewerAddress(answer),
            title: "3D view of the patient’s arm, the targets and the latest reach",
            class: "view3d-frame",
            allow: "fullscreen",
          }),
        );
        fitFrame(body);
        fullScreen.disabled = false;
        window.setTimeout(() => {
          if (panel.isConnected) open();
        }, Math.max(answer.expires_in - 60, 30) * 1000);
      })
      .catch(unavailable);
  const unavailable = (error) => {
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
  };
  open();
  return panel;
}

/** The viser page of a view, on the host this dashboard was loaded from. */
function viewerAddress(view) {
  const secure = location.protocol === "https:";
  const origin = `${location.hostname}:${view.port}`;
  const socket = `${secure ? "wss:" : "ws:"}//${origin}${view.path}`;
  return `${secure ? "https:" : "http:"}//${origin}/?websocket=${encodeURIComponent(socket)}`;
}

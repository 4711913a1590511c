// ==== 3D VIEW PANEL (viser) — to be wired by the lead =====================================
//
// The live session view puts this panel beside its charts. It asks the server where the
// session's 3D scene is (GET /api/sessions/{id}/view) and embeds that page in an iframe.
// Until the route exists (404), the panel says "3D view unavailable".
//
// Assumed answer: {"url": "<address of the viser page for this session>"}. If the field gets
// another name, change VIEW_URL_FIELD; nothing else here depends on it.

import * as api from "../api.js";
import { h, replace } from "../dom.js";

const VIEW_URL_FIELD = "url";

export function view3dPanel(sessionId) {
  const body = h(
    "div",
    { class: "view3d-body" },
    h("p", { class: "muted" }, "Looking for the 3D view…"),
  );
  const panel = h(
    "section",
    {
      class: "panel view3d",
      "aria-labelledby": `view3d-title-${sessionId}`,
      dataset: { panel: "view3d" },
    },
    h("h2", { id: `view3d-title-${sessionId}` }, "3D view"),
    body,
  );
  api
    .getView(sessionId)
    .then((answer) => {
      const url = answer?.[VIEW_URL_FIELD];
      if (!url) throw new Error("no view URL");
      replace(
        body,
        h("iframe", {
          src: url,
          title: "3D view of the arm, the targets and the latest reach",
          class: "view3d-frame",
          loading: "lazy",
        }),
      );
    })
    .catch((error) => {
      if (error?.status === 401) return;
      replace(
        body,
        h(
          "p",
          { class: "view3d-unavailable", role: "status" },
          "3D view unavailable",
          h("span", { class: "hint" }, "The charts show everything the session has measured."),
        ),
      );
    });
  return panel;
}

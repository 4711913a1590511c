// The clinicians' notes on a session: timestamped, signed, oldest first; printed in the
// session report and exported with it.

import * as api from "../api.js";
import { h, replace } from "../dom.js";
import { describe } from "../errors.js";
import { dateTime } from "../format.js";

export function notesPanel(sessionId) {
  const list = h("ol", { class: "notes", "aria-live": "polite" });
  const text = h("textarea", { id: "note-text", rows: "2", maxlength: "5000" });
  const error = h("p", { class: "action-error", role: "alert", hidden: true });

  function show(notes) {
    replace(
      list,
      notes.length
        ? notes.map((note) =>
            h(
              "li",
              {},
              h("span", { class: "note-meta" }, `${dateTime(note.at)}${note.reach ? ` · at reach ${note.reach}` : ""} · ${note.author}`),
              h("span", { class: "note-text" }, note.text),
            ),
          )
        : h("li", { class: "hint" }, "No notes yet."),
    );
  }

  async function add(event) {
    event.preventDefault();
    error.hidden = true;
    try {
      await api.addNote(sessionId, text.value);
      text.value = "";
      show(await api.listNotes(sessionId));
    } catch (failure) {
      if (failure.status === 401) return;
      error.textContent = describe(failure, { thing: "session" });
      error.hidden = false;
    }
  }

  api.listNotes(sessionId).then(show, () => show([]));
  return h(
    "section",
    { class: "panel notes-panel", "aria-labelledby": "notes-title" },
    h("h2", { id: "notes-title" }, "Notes"),
    list,
    h(
      "form",
      { onsubmit: add },
      h("label", { for: "note-text" }, "Add a note"),
      text,
      h("button", { type: "submit", class: "button secondary" }, "Add note"),
      error,
    ),
  );
}

// The patient list: search by code or name; each patient's running session (kept up to date
// while the list is open), last session and personalized θ; archived patients on request.
//
// The page is built once around a small state (the patients last fetched, and what the table
// shows): `show` filters them by the search and updates the count in place, `refresh` asks
// api.js again every few seconds and when archived patients are asked for.

import * as api from "../api.js";
import { SessionState } from "../constants.js";
import { h, heading, replace, table } from "../dom.js";
import { describe } from "../errors.js";
import { dateTime, SIDE_WORDS, theta } from "../format.js";
import { acceptedFrom } from "./decision.js";

/** How often the list asks again, so a running session's reach count moves on by itself. */
export const REFRESH_MS = 4000;

/** "Session 12 running, reach 40 of 150" */
export function liveWords(live) {
  const doing = live.state === SessionState.paused ? "paused" : "running";
  return `Session ${live.id} ${doing}, reach ${live.scored_reaches} of ${live.iterations}`;
}

const COLUMNS = ["Code", "Name", "Side", "Now", "Last session", ["Personalized θ", "num"]];

/** The running or paused session of a patient, linked; a dash when there is none. */
function liveCell(live) {
  return h(
    "td",
    { class: "live-cell" },
    live
      ? h(
          "a",
          { class: "live-session", href: `#/sessions/${live.id}`, dataset: { state: live.state } },
          liveWords(live),
        )
      : h("span", { class: "muted" }, "—"),
  );
}

function patientRow(p) {
  return h(
    "tr",
    { dataset: { patient: String(p.id) }, class: p.archived_at ? "archived" : null },
    h(
      "th",
      { scope: "row" },
      h("a", { href: `#/patients/${p.id}` }, p.code),
      p.archived_at ? [" ", h("span", { class: "archived-chip" }, "Archived")] : null,
    ),
    h("td", {}, p.display_name ?? "—"),
    h("td", {}, SIDE_WORDS[p.side] ?? "—"),
    liveCell(p.live_session),
    h("td", {}, p.last_session_at ? dateTime(p.last_session_at) : "No session yet"),
    h("td", { class: "num theta" }, theta(p.personalized_theta), h("br"), acceptedFrom(p)),
  );
}

/** The patients whose code or name holds every word of `search`. */
function matching(patients, search) {
  const words = search.trim().toLowerCase().split(/\s+/).filter(Boolean);
  return patients.filter((p) => {
    const text = `${p.code} ${p.display_name ?? ""}`.toLowerCase();
    return words.every((word) => text.includes(word));
  });
}

/** "3 patients, 1 of them archived", "1 of 3 patients match …", or what to do with none. */
function countWords(patients, shown, search, archivedToo) {
  if (!patients.length) {
    return archivedToo
      ? "No patients, archived or not."
      : "No patients yet. Add the first one with “New patient”.";
  }
  if (shown.length !== patients.length) {
    return `${shown.length} of ${patients.length} patients match “${search.trim()}”`;
  }
  const archived = patients.filter((p) => p.archived_at).length;
  const total = `${patients.length} patient${patients.length === 1 ? "" : "s"}`;
  return `${total}${archived ? `, ${archived} of them archived` : ""}`;
}

/** The search box, the archived check box, the count, the problem line and the table. */
function listElements() {
  return {
    search: h("input", {
      type: "search",
      id: "patient-search",
      placeholder: "Code or name",
      autocomplete: "off",
      spellcheck: "false",
    }),
    showArchived: h("input", { type: "checkbox", id: "show-archived" }),
    count: h("p", { class: "count", role: "status", "aria-live": "polite" }),
    problem: h("p", { class: "action-error", role: "alert", hidden: true }),
    body: h("tbody"),
  };
}

/** The table and the count from `state`'s patients and the search. */
function show(state, parts) {
  const shown = matching(state.patients, parts.search.value);
  // Rebuilt only when something changed, so a refresh never takes the keyboard's place.
  const json = JSON.stringify(shown);
  if (json !== state.shownJson) replace(parts.body, shown.map(patientRow));
  state.shownJson = json;
  parts.table.hidden = shown.length === 0;
  parts.count.textContent = countWords(
    state.patients,
    shown,
    parts.search.value,
    parts.showArchived.checked,
  );
}

/** The list asked for again (with the archived patients when asked for), then shown. */
async function refresh(state, parts) {
  try {
    state.patients = await api.listPatients({ archived: parts.showArchived.checked });
    parts.problem.hidden = true;
  } catch (error) {
    if (error.status === 401) return;
    parts.problem.textContent = `The list could not be updated: ${describe(error)}`;
    parts.problem.hidden = false;
  }
  show(state, parts);
}

function listPanel(parts) {
  return h(
    "div",
    { class: "panel" },
    h(
      "div",
      { class: "list-tools" },
      h(
        "div",
        { class: "search" },
        h("label", { for: "patient-search" }, "Search patients"),
        parts.search,
      ),
      h(
        "div",
        { class: "choice show-archived" },
        parts.showArchived,
        h("label", { for: "show-archived" }, "Show archived patients"),
      ),
    ),
    parts.count,
    parts.problem,
    h("div", { class: "table-wrap" }, parts.table),
  );
}

export async function render(view) {
  const state = { patients: await api.listPatients(), shownJson: null };
  const parts = listElements();
  parts.table = table("patients", "Patients", COLUMNS, parts.body);
  parts.search.addEventListener("input", () => show(state, parts));
  parts.showArchived.addEventListener("change", () => refresh(state, parts));
  const timer = setInterval(() => refresh(state, parts), REFRESH_MS);
  view.append(
    h(
      "div",
      { class: "view-head" },
      heading("Patients"),
      h("a", { class: "button primary", href: "#/patients/new" }, "New patient"),
    ),
    listPanel(parts),
  );
  show(state, parts);
  return () => clearInterval(timer);
}

// Building DOM nodes. Data always goes in as text (text nodes, textContent), never as HTML.

const PROPERTIES = new Set(["value", "checked", "disabled", "hidden", "selected", "open"]);

/**
 * h("button", {class: "button", onclick: f}, "Start") → <button class="button">Start</button>
 * Children: strings and numbers become text nodes; null, undefined and false are skipped;
 * arrays are flattened.
 */
export function h(tag, attributes = {}, ...children) {
  const element = document.createElement(tag);
  for (const [name, value] of Object.entries(attributes)) {
    if (value === null || value === undefined || value === false) continue;
    if (name.startsWith("on") && typeof value === "function") {
      element.addEventListener(name.slice(2), value);
    } else if (name === "dataset") {
      Object.assign(element.dataset, value);
    } else if (PROPERTIES.has(name)) {
      element[name] = value;
    } else {
      element.setAttribute(name, value === true ? "" : String(value));
    }
  }
  append(element, children);
  return element;
}

export function append(parent, children) {
  for (const child of children.flat(Infinity)) {
    if (child === null || child === undefined || child === false) continue;
    parent.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return parent;
}

/** Replace every child of `parent`. */
export function replace(parent, ...children) {
  parent.replaceChildren();
  return append(parent, children);
}

let uniqueCounter = 0;

/** An id for a label's `for` or an `aria-describedby`. */
export function uniqueId(prefix) {
  uniqueCounter += 1;
  return `${prefix}-${uniqueCounter}`;
}

/** The page's main heading: focused after each navigation so keyboard and screen-reader users
 * start at the top of the new view. */
export function heading(text, level = 1) {
  return h(`h${level}`, { tabindex: "-1", class: "view-title" }, text);
}

/** The breadcrumb from the patient list through `patient`'s page to `here`. */
export function patientCrumbs(patient, here) {
  return h(
    "nav",
    { class: "crumbs", "aria-label": "Breadcrumb" },
    h("a", { href: "#/patients" }, "Patients"),
    " › ",
    h("a", { href: `#/patients/${patient.id}` }, patient.code),
    ` › ${here}`,
  );
}

/** A table of `className` with a caption for screen readers, a head row of `columns` (a
 * label, or [label, class]) and `body` (its tbody). */
export function table(className, caption, columns, body) {
  return h(
    "table",
    { class: `table ${className}` },
    h("caption", { class: "visually-hidden" }, caption),
    h(
      "thead",
      {},
      h(
        "tr",
        {},
        columns.map((column) => {
          const [label, cls] = Array.isArray(column) ? column : [column, null];
          return h("th", { scope: "col", class: cls }, label);
        }),
      ),
    ),
    body,
  );
}

// Page elements built from data as text, never as markup: the dashboard, replay and history
// pages fill their tables and pickers through these, so a recorded or live string (run
// metadata, metric names, parameter descriptions) cannot inject HTML or script.
"use strict";

const dom = {
  // A new element: attrs become attributes (`text`: its text content), kids are nodes or text.
  el(tag, attrs = {}, ...kids) {
    const node = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs)) {
      if (v === null || v === undefined || v === false) continue;
      if (k === "text") node.textContent = String(v); else node.setAttribute(k, v === true ? "" : String(v));
    }
    for (const kid of kids) node.append(kid instanceof Node ? kid : String(kid));
    return node;
  },
  // A table row: each cell a node or text (strings and numbers are shown as they are).
  row(cells, attrs = {}) {
    return dom.el("tr", attrs, ...cells.map((c) => dom.el("td", {}, c === null || c === undefined ? "" : c)));
  },
  // Replace a table body's (or head's) rows.
  fill(section, rows) { section.replaceChildren(...rows); },
  // Replace a select's options: [value, text] pairs; `selected` is the value to select.
  options(select, pairs, selected) {
    select.replaceChildren(...pairs.map(([value, text]) => dom.el("option", { value, text, selected: value === selected })));
  },
};

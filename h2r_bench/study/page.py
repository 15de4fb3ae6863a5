"""The rater's page: one static HTML file with the study inlined (works from file://, no network).

Per rater (``?rater=NAME`` or the name typed at the start) the items and, in preference studies, the
candidates are shuffled with a PRNG seeded by the study id and the rater's name, so two raters see
different orders and the same rater always the same. Answers live in ``localStorage`` and are
exported as ``{"study", "rater", "answers": [{"item", "choice"}]}`` (a download, also shown on the
page). Keys: success s/1 = success, f/2 = failure; embodiment y/1 = match, n/2 = mismatch;
preference 1-9 = the candidate with that number; left/right arrows move; e exports.
"""

from __future__ import annotations

import html
import json
from typing import Any

_TEMPLATE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; media-src 'self' file: blob:; img-src 'self' file:; style-src 'unsafe-inline'; script-src 'unsafe-inline'">
<title>h2r-bench expert study</title>
<style>
body { font: 15px/1.4 system-ui, sans-serif; margin: 1em auto; max-width: 1400px; padding: 0 1em; color: #222; }
header { display: flex; gap: 1em; align-items: center; flex-wrap: wrap; }
progress { width: 20em; }
.row { display: flex; gap: 1em; flex-wrap: wrap; align-items: flex-start; margin: 1em 0; }
figure { margin: 0; text-align: center; }
figure.picked { outline: 4px solid #2a7; }
video, img { width: 416px; max-width: 100%; background: #000; }
figcaption { font-weight: 600; }
button { font: inherit; padding: .4em 1em; }
button.chosen { background: #2a7; color: #fff; }
.keys { color: #555; }
pre#export { white-space: pre-wrap; background: #f4f4f4; padding: .5em; max-height: 12em; overflow: auto; }
</style>
</head>
<body data-ready="0" data-done="0">
<script id="study-data" type="application/json">__STUDY__</script>
<header><h1>Expert study</h1><span id="who"></span><progress id="progress" value="0" max="1"></progress>
<span id="count"></span></header>
<section id="start">
<p>__QUESTION__</p>
<label>Your rater name: <input id="rater" autocomplete="off"></label> <button id="go">Start (Enter)</button>
</section>
<main id="main" hidden>
<p id="question"></p>
<p class="keys" id="keys"></p>
<div class="row" id="videos"></div>
<div class="row" id="buttons"></div>
<div class="row"><button id="prev">&larr; previous</button><button id="next">next &rarr;</button>
<button id="export-btn">export answers (e)</button></div>
<pre id="export" hidden></pre>
</main>
<script>
"use strict";
const study = JSON.parse(document.getElementById("study-data").textContent);
const binary = study.kind !== "preference";
const KEYS = {success: [["s", "1"], ["f", "2"]], embodiment: [["y", "1"], ["n", "2"]]};
let rater = null, order = [], pos = 0, answers = {}, candOrder = {};

function hash(text) {  // FNV-1a, 32 bit
  let h = 0x811c9dc5;
  for (let i = 0; i < text.length; i++) { h ^= text.charCodeAt(i); h = Math.imul(h, 0x01000193) >>> 0; }
  return h >>> 0;
}
function prng(seed) {  // mulberry32
  return function () {
    seed = (seed + 0x6D2B79F5) >>> 0; let t = seed;
    t = Math.imul(t ^ (t >>> 15), t | 1); t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}
function shuffled(list, seedText) {
  const out = list.slice(), rand = prng(hash(seedText));
  for (let i = out.length - 1; i > 0; i--) { const j = Math.floor(rand() * (i + 1)); [out[i], out[j]] = [out[j], out[i]]; }
  return out;
}
function storageKey() { return "h2r-study:" + study.study + ":" + rater; }
function save() { localStorage.setItem(storageKey(), JSON.stringify({answers: answers, pos: pos})); }
function start(name) {
  rater = name.trim();
  if (!rater) return;
  order = shuffled(study.items.map((_, i) => i), study.study + "|" + rater);
  for (const item of study.items) candOrder[item.item] = shuffled(item.candidates, study.study + "|" + rater + "|" + item.item);
  const saved = JSON.parse(localStorage.getItem(storageKey()) || "null");
  if (saved) { answers = saved.answers || {}; pos = Math.min(saved.pos || 0, order.length - 1); }
  document.getElementById("start").hidden = true;
  document.getElementById("main").hidden = false;
  document.getElementById("who").textContent = "rater: " + rater;
  document.getElementById("question").textContent = study.question;
  document.getElementById("keys").textContent = binary
    ? "keys: " + study.choices.map((c, i) => KEYS[study.kind][i].join(" or ") + " = " + c).join(", ") + "; arrows move; e exports"
    : "keys: 1-9 pick the video with that number; arrows move; e exports";
  show();
  document.body.dataset.ready = "1";
}
function el(tag, attrs, text) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, v);
  if (text !== undefined) node.textContent = text;
  return node;
}
function figure(caption, src, isImage) {
  const fig = el("figure");
  fig.append(isImage ? el("img", {src: src, alt: caption})
                     : el("video", {src: src, muted: "", loop: "", autoplay: "", playsinline: "", controls: "", preload: "auto"}));
  fig.append(el("figcaption", {}, caption));
  return fig;
}
function show() {
  const item = study.items[order[pos]];
  const chosen = answers[item.item];
  const videos = document.getElementById("videos"), buttons = document.getElementById("buttons");
  videos.replaceChildren(figure("human demonstration", item.demo));
  if (item.reference) videos.append(figure("reference robot", item.reference, true));
  buttons.replaceChildren();
  const cands = candOrder[item.item];
  cands.forEach((c, i) => {
    const fig = figure(binary ? "robot video" : "video " + (i + 1), c.video);
    if (!binary && chosen === c.id) fig.className = "picked";
    videos.append(fig);
  });
  const options = binary ? study.choices : cands.map(c => c.id);
  options.forEach((choice, i) => {
    const b = el("button", {"data-choice": choice}, binary ? choice + " (" + KEYS[study.kind][i][0] + ")" : "video " + (i + 1) + " (" + (i + 1) + ")");
    if (chosen === choice) b.className = "chosen";
    b.addEventListener("click", () => answer(choice));
    buttons.append(b);
  });
  const done = Object.keys(answers).length;
  const progress = document.getElementById("progress");
  progress.max = order.length; progress.value = done;
  document.getElementById("count").textContent = "item " + (pos + 1) + " of " + order.length + ", " + done + " answered";
  document.body.dataset.item = item.item;
  document.body.dataset.answered = String(done);
  document.body.dataset.done = done === order.length ? "1" : "0";
}
function answer(choice) {
  answers[study.items[order[pos]].item] = choice;
  const next = order.findIndex((idx, k) => k > pos && !(study.items[idx].item in answers));
  const first = order.findIndex(idx => !(study.items[idx].item in answers));
  pos = next >= 0 ? next : first >= 0 ? first : pos;
  save(); show();
}
function move(step) { pos = Math.max(0, Math.min(order.length - 1, pos + step)); save(); show(); }
function exportAnswers() {
  const out = {study: study.study, rater: rater,
               answers: study.items.filter(it => it.item in answers).map(it => ({item: it.item, choice: answers[it.item]}))};
  const text = JSON.stringify(out, null, 1);
  const pre = document.getElementById("export");
  pre.textContent = text; pre.hidden = false;
  const a = el("a", {href: URL.createObjectURL(new Blob([text], {type: "application/json"})),
                     download: "answers-" + rater.replace(/[^A-Za-z0-9_-]/g, "_") + ".json"});
  document.body.append(a); a.click(); a.remove();
  document.body.dataset.exported = "1";
}
document.addEventListener("keydown", ev => {
  if (rater === null) { if (ev.key === "Enter") start(document.getElementById("rater").value); return; }
  if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
  const key = ev.key.toLowerCase();
  if (key === "arrowleft") return move(-1);
  if (key === "arrowright") return move(1);
  if (key === "e") return exportAnswers();
  const item = study.items[order[pos]];
  if (binary) {
    KEYS[study.kind].forEach((keys, i) => { if (keys.includes(key)) answer(study.choices[i]); });
  } else if (/^[1-9]$/.test(key)) {
    const c = candOrder[item.item][Number(key) - 1];
    if (c) answer(c.id);
  }
});
document.getElementById("go").addEventListener("click", () => start(document.getElementById("rater").value));
document.getElementById("prev").addEventListener("click", () => move(-1));
document.getElementById("next").addEventListener("click", () => move(1));
document.getElementById("export-btn").addEventListener("click", exportAnswers);
const fromUrl = new URLSearchParams(location.search).get("rater");
if (fromUrl) start(fromUrl); else document.getElementById("rater").focus();
</script>
</body>
</html>
"""


def render_page(public: dict[str, Any]) -> str:
    """index.html for a study (``public`` = study.json's content, inlined so the page works from file://)."""
    data = json.dumps(public, ensure_ascii=True).replace("<", "\\u003c")  # no "</script>" inside the JSON
    return _TEMPLATE.replace("__QUESTION__", html.escape(public["question"])).replace("__STUDY__", data)

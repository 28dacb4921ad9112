// TourPref question page: a person's marks on regions (templates/_marks.html). A click on a region on either map,
// or on its row of the visits table, turns its mark from none to "matters" to "not-of-interest" and back to none;
// Enter or Space on a region of a map does the same, and the form below the table works with or without script.
// Marks go through the REST API (PUT/DELETE /api/v1/sessions/{id}/marks/{region}); the page is then loaded again,
// since the question is asked again in the light of the marks. Marked regions are drawn on both maps. No framework.
(function () {
  "use strict";
  var box = document.querySelector("[data-marks-session]");
  if (!box) return;
  var session = box.dataset.marksSession;
  var token = box.dataset.marksToken;
  var marks = {};  // region index -> mark word
  JSON.parse(box.dataset.marks || "[]").forEach(function (m) { marks[m.region] = m.mark; });
  var words = JSON.parse(box.dataset.markWords || "{}");
  var status = box.querySelector("[data-testid='marks-status']");
  var CYCLE = [null, "matters", "not-of-interest"];
  // Thick solid purple: matters; faint dotted grey with a pale fill: not of interest. Neither colour is a robot's.
  var STYLES = {
    "matters": { color: "#5b2a86", weight: 5, dashArray: null, opacity: 1 },
    "not-of-interest": { color: "#6b6b6b", weight: 2, dashArray: "1 5", opacity: 1, fillOpacity: 0.15 }
  };

  function next(region) {
    var now = marks[region] || null;
    return CYCLE[(CYCLE.indexOf(now) + 1) % CYCLE.length];
  }

  function say(text) {
    if (!status) return;
    status.textContent = text;
    status.hidden = !text;
  }

  // A mark through the REST API with the session's key; without one (or without fetch) the form posts instead.
  function send(region, mark, fallback) {
    if (!token || !window.fetch) { if (fallback) fallback(); return; }
    var busy = document.getElementById("busy");
    var opts = { method: mark ? "PUT" : "DELETE", headers: { "Authorization": "Bearer " + token } };
    if (mark) {
      opts.headers["Content-Type"] = "application/json";
      opts.body = JSON.stringify({ mark: mark });
    }
    if (busy) busy.hidden = false;
    fetch("/api/v1/sessions/" + encodeURIComponent(session) + "/marks/" + region, opts)
      .then(function (r) {
        if (r.ok) { window.location.assign("/s/" + encodeURIComponent(session) + "?notice=marked"); return; }
        return r.json().then(function (e) { throw new Error(e.detail || ("error " + r.status)); });
      })
      .catch(function (err) {
        if (busy) busy.hidden = true;
        say("The mark was not taken: " + err.message);
      });
  }

  function cycle(region, name) {
    var mark = next(region);
    say((name ? name + ": " : "") + (mark ? words[mark] : "no mark") + "…");
    send(region, mark, null);
  }

  // The forms of the partial: sent through the API when the script can, posted as they are otherwise.
  box.querySelectorAll("form.mark-form").forEach(function (form) {
    form.addEventListener("submit", function (ev) {
      var button = ev.submitter;
      var region = form.elements.region.value;
      var value = button && button.value ? button.value : "none";
      if (!token || !window.fetch) return;
      ev.preventDefault();
      send(region, value === "none" ? null : value, function () { form.submit(); });
    });
  });

  // The visits table lists the regions in their order: row i is region i.
  document.querySelectorAll("table.visits tbody tr").forEach(function (row, i) {
    row.classList.add("markable");
    if (marks[i]) row.classList.add("marked-" + marks[i]);
    row.title = "Click to change your mark on this region";
    row.addEventListener("click", function () {
      var cell = row.querySelector("td");
      cycle(i, cell ? cell.textContent : "");
    });
  });

  // Both maps: each region's shape (and the marker of a small one) carries its index as its GeoJSON feature id.
  // This file is deferred, so it runs after the maps' inline scripts have made them.
  document.querySelectorAll(".folium-map").forEach(function (div) {
    var map = window[div.id];
    if (!map || typeof map.eachLayer !== "function") return;
    map.eachLayer(function (layer) {
      var f = layer.feature;
      if (!f || typeof f.id !== "number" || !f.properties || !("label" in f.properties || "name" in f.properties)) return;
      var region = f.id;
      if (marks[region] && layer.setStyle) layer.setStyle(STYLES[marks[region]]);
      var name = (box.querySelector("#mark-region option[value='" + region + "']") || {}).textContent || "";
      layer.on("click", function () { cycle(region, name.replace(/ \(.*\)$/, "")); });
      var el = layer.getElement ? layer.getElement() : null;
      if (el) {
        el.addEventListener("keydown", function (ev) {
          if (ev.key !== "Enter" && ev.key !== " ") return;
          ev.preventDefault();
          ev.stopPropagation();
          cycle(region, name.replace(/ \(.*\)$/, ""));
        });
      }
    });
  });

  // After a mark the page comes back here: keyboard users land on the marks again.
  if (/[?&]notice=marked\b/.test(window.location.search)) {
    box.focus();
  }
})();

// The start page's drawing form: regions drawn as polygons on a Leaflet map, the depot and each robot's own
// start and end placed by clicking, sent as the GeoJSON an upload takes (app/routes/draw.py). No framework.
(function () {
  "use strict";
  var form = document.getElementById("draw-form");
  var mapDiv = document.getElementById("draw-map");
  if (!form || !mapDiv || !window.L) return;

  var maxRobots = +form.dataset.maxRobots || 8;
  // Robot colours as on the plan maps (app/geo.py ROBOT_COLOURS, given by the page).
  var COLOURS = (form.dataset.colours || "#000000").split(",");
  var statusEl = document.getElementById("draw-status");
  var regionList = document.getElementById("draw-regions");
  var robotRows = document.getElementById("draw-robots");
  var depotAt = document.getElementById("draw-depot-at");
  var btnRegion = document.getElementById("draw-region");
  var btnFinish = document.getElementById("draw-finish");
  var btnDepot = document.getElementById("draw-depot");
  var pointer = document.getElementById("draw-pointer");

  // The Great Barrier Reef between Cairns and Townsville, where the built-in scenarios lie.
  var map = L.map(mapDiv, { doubleClickZoom: false }).setView([-18.2, 146.3], 8);
  L.control.scale({ imperial: false }).addTo(map);
  window.tourprefViewLand(map);  // static/app.js: the coastline under the drawing

  var mode = null;          // null | "region" | "depot" | {robot: k, which: "start" | "end"}
  var regions = [];         // {latlngs, layer, name}
  var current = null;       // the region being drawn: {latlngs, line, dots}
  var depot = null;         // {latlng, marker}
  var robots = [];          // {budget, own, start, end, startMarker, endMarker}

  function say(text) { statusEl.textContent = text; }
  function fmt(ll) { return ll.lng.toFixed(5) + ", " + ll.lat.toFixed(5); }
  function round(x) { return Math.round(x * 1e6) / 1e6; }
  function pos(ll) { return [round(ll.lng), round(ll.lat)]; }

  function setMode(m) {
    mode = m;
    btnRegion.setAttribute("aria-pressed", m === "region" ? "true" : "false");
    btnDepot.setAttribute("aria-pressed", m === "depot" ? "true" : "false");
    btnFinish.disabled = m !== "region";
  }

  // -- regions ------------------------------------------------------------------------------------------
  function startRegion() {
    if (current) return;
    setMode("region");
    current = { latlngs: [], line: L.polyline([], { color: "#0b5cad", weight: 2, dashArray: "4 4" }).addTo(map), dots: [] };
    say("Click the corners of the region on the map, then 'Finish the region'.");
  }

  function addCorner(ll) {
    current.latlngs.push(ll);
    current.line.setLatLngs(current.latlngs);
    current.dots.push(L.circleMarker(ll, { radius: 4, color: "#0b5cad", weight: 2, fillOpacity: 1, bubblingMouseEvents: true }).addTo(map));
    say(current.latlngs.length + " corner" + (current.latlngs.length === 1 ? "" : "s") + "; 'Finish the region' when done.");
  }

  function addRegion(latlngs, name) {
    var r = { latlngs: latlngs, name: name, layer: null };
    r.layer = L.polygon(latlngs, { color: "#34495e", weight: 1, fillColor: "#8da0b3", fillOpacity: 0.5 }).addTo(map);
    r.layer.bindTooltip(name);
    regions.push(r);
    renderRegions();
    return r;
  }

  function finishRegion() {
    if (!current) return;
    if (current.latlngs.length < 3) { say("A region needs at least three corners: click more on the map."); return; }
    var latlngs = current.latlngs;
    cancelRegion();
    addRegion(latlngs, "Region " + (regions.length + 1));
    say("Region added: name it in the list below, draw another, or place the depot.");
  }

  function cancelRegion() {
    if (!current) return;
    map.removeLayer(current.line);
    current.dots.forEach(function (d) { map.removeLayer(d); });
    current = null;
    setMode(null);
  }

  function renderRegions() {
    regionList.textContent = "";
    regions.forEach(function (r, i) {
      var li = document.createElement("li");
      var input = document.createElement("input");
      input.type = "text";
      input.value = r.name;
      input.maxLength = 200;
      input.setAttribute("aria-label", "Name of region " + (i + 1));
      input.setAttribute("data-testid", "region-name-" + (i + 1));
      input.addEventListener("input", function () { r.name = input.value; r.layer.setTooltipContent(input.value || "Region " + (i + 1)); });
      var del = document.createElement("button");
      del.type = "button";
      del.textContent = "Remove";
      del.setAttribute("aria-label", "Remove region " + (i + 1));
      del.addEventListener("click", function () {
        map.removeLayer(r.layer);
        regions.splice(regions.indexOf(r), 1);
        renderRegions();
      });
      li.appendChild(input);
      li.appendChild(document.createTextNode(" " + r.latlngs.length + " corners "));
      li.appendChild(del);
      regionList.appendChild(li);
    });
  }

  // -- depot and robots' own points ---------------------------------------------------------------------
  function pin(ll, colour, label) {
    var m = L.circleMarker(ll, { radius: 8, color: "#000", weight: 2, fillColor: colour, fillOpacity: 1 }).addTo(map);
    m.bindTooltip(label, { permanent: false });
    return m;
  }

  function placeDepot(ll) {
    if (depot) map.removeLayer(depot.marker);
    depot = { latlng: ll, marker: pin(ll, "#ffd700", "Depot") };
    depotAt.textContent = "Depot: " + fmt(ll) + " (longitude, latitude).";
    setMode(null);
    say("Depot placed. Set the robots' budgets below, then start.");
  }

  function placeOwn(k, which, ll) {
    var r = robots[k];
    var key = which + "Marker";
    if (r[key]) map.removeLayer(r[key]);
    r[which] = ll;
    r[key] = pin(ll, COLOURS[k % COLOURS.length], (which === "start" ? "Start" : "End") + " of robot " + (k + 1));
    setMode(null);
    renderRobots();
    say("Robot " + (k + 1) + "'s " + which + " placed.");
  }

  function addRobot(budget) {
    if (robots.length >= maxRobots) { say("A fleet has at most " + maxRobots + " robots."); return; }
    robots.push({ budget: budget || "", own: false, start: null, end: null, startMarker: null, endMarker: null });
    renderRobots();
  }

  function removeRobot() {
    if (robots.length <= 1) return;
    var r = robots.pop();
    if (r.startMarker) map.removeLayer(r.startMarker);
    if (r.endMarker) map.removeLayer(r.endMarker);
    renderRobots();
  }

  function button(text, testid, onclick) {
    var b = document.createElement("button");
    b.type = "button";
    b.textContent = text;
    b.setAttribute("data-testid", testid);
    b.addEventListener("click", onclick);
    return b;
  }

  function renderRobots() {
    robotRows.textContent = "";
    robots.forEach(function (r, k) {
      var tr = document.createElement("tr");
      var name = document.createElement("td");
      var sw = document.createElement("span");
      sw.className = "swatch";
      sw.style.background = COLOURS[k % COLOURS.length];
      name.appendChild(sw);
      name.appendChild(document.createTextNode(" " + (k + 1)));
      var bud = document.createElement("td");
      var input = document.createElement("input");
      input.type = "text";
      input.name = "budget_km";
      input.inputMode = "decimal";
      input.value = r.budget;
      input.placeholder = "paper rule";
      input.setAttribute("aria-label", "Budget of robot " + (k + 1) + " in km");
      input.setAttribute("data-testid", "robot-budget-" + (k + 1));
      input.addEventListener("input", function () { r.budget = input.value; });
      bud.appendChild(input);
      var where = document.createElement("td");
      var label = document.createElement("label");
      var own = document.createElement("input");
      own.type = "checkbox";
      own.checked = r.own;
      own.setAttribute("data-testid", "robot-own-" + (k + 1));
      own.addEventListener("change", function () {
        r.own = own.checked;
        if (!r.own) {
          ["startMarker", "endMarker"].forEach(function (m) { if (r[m]) { map.removeLayer(r[m]); r[m] = null; } });
          r.start = r.end = null;
        }
        renderRobots();
      });
      label.appendChild(own);
      label.appendChild(document.createTextNode(" its own start and end (else the depot)"));
      where.appendChild(label);
      var pts = document.createElement("td");
      if (r.own) {
        pts.appendChild(button("Place start", "robot-start-" + (k + 1), function () {
          cancelRegion(); setMode({ robot: k, which: "start" }); say("Click the map where robot " + (k + 1) + " starts.");
        }));
        pts.appendChild(document.createTextNode(" "));
        pts.appendChild(button("Place end", "robot-end-" + (k + 1), function () {
          cancelRegion(); setMode({ robot: k, which: "end" }); say("Click the map where robot " + (k + 1) + " ends.");
        }));
        var at = document.createElement("span");
        at.className = "small";
        at.textContent = " start " + (r.start ? fmt(r.start) : "not placed") + "; end " + (r.end ? fmt(r.end) : "as the start");
        pts.appendChild(at);
      } else {
        pts.className = "small";
        pts.textContent = "the depot";
      }
      [name, bud, where, pts].forEach(function (td) { tr.appendChild(td); });
      robotRows.appendChild(tr);
    });
    document.getElementById("draw-robot-count").value = String(robots.length);
  }

  // -- the map and the tools ----------------------------------------------------------------------------
  map.on("click", function (e) {
    if (mode === "region") addCorner(e.latlng);
    else if (mode === "depot") placeDepot(e.latlng);
    else if (mode && typeof mode === "object") placeOwn(mode.robot, mode.which, e.latlng);
  });
  map.on("mousemove", function (e) { pointer.textContent = "pointer at " + fmt(e.latlng); });
  btnRegion.addEventListener("click", startRegion);
  btnFinish.addEventListener("click", finishRegion);
  btnDepot.addEventListener("click", function () { cancelRegion(); setMode("depot"); say("Click the map where the depot is."); });
  document.getElementById("draw-add-robot").addEventListener("click", function () { addRobot(""); });
  document.getElementById("draw-remove-robot").addEventListener("click", removeRobot);

  // -- the drawing as GeoJSON ---------------------------------------------------------------------------
  function drawing() {
    var feats = regions.map(function (r, i) {
      var ring = r.latlngs.map(pos);
      ring.push(ring[0]);
      return { type: "Feature", properties: { name: (r.name || "").trim() || "Region " + (i + 1) }, geometry: { type: "Polygon", coordinates: [ring] } };
    });
    var mixed = robots.some(function (r) { return r.own; });
    var fleetDepot = depot ? depot.latlng : null;
    function point(ll, role, k) {
      return { type: "Feature", properties: { role: role, robot: k + 1 }, geometry: { type: "Point", coordinates: pos(ll) } };
    }
    if (mixed) {
      robots.forEach(function (r, k) {
        if (r.own && r.start) {
          feats.push(point(r.start, "start", k));
          if (r.end) feats.push(point(r.end, "end", k));
        } else if (!r.own && fleetDepot) {
          feats.push(point(fleetDepot, "depot", k));  // so the fleet has all its robots, this one at the depot
        }
      });
      if (!fleetDepot) fleetDepot = robots[0].start;  // every robot has its own points: the depot is not used
    }
    return { type: "FeatureCollection", features: feats, depot: fleetDepot ? pos(fleetDepot) : null };
  }

  form.addEventListener("submit", function (ev) {
    if (current && current.latlngs.length >= 3) finishRegion();
    var missing = robots.findIndex(function (r) { return r.own && !r.start; });
    if (missing >= 0) {
      ev.preventDefault();
      say("Place robot " + (missing + 1) + "'s start (or untick its own start and end).");
      return;
    }
    document.getElementById("draw-geojson").value = JSON.stringify(drawing());
  });

  // -- a drawing sent back with an error: shown again to be corrected -----------------------------------
  var budgets = [];
  try { budgets = JSON.parse(form.dataset.budgets || "[]"); } catch (e) { budgets = []; }
  var initial = null;
  try { initial = form.dataset.initial ? JSON.parse(form.dataset.initial) : null; } catch (e) { initial = null; }
  var own = {};
  if (initial && Array.isArray(initial.features)) {
    initial.features.forEach(function (f) {
      var g = f && f.geometry, p = (f && f.properties) || {};
      if (!g) return;
      if (g.type === "Polygon" && Array.isArray(g.coordinates) && g.coordinates[0]) {
        var ring = g.coordinates[0].slice(0, -1).map(function (c) { return L.latLng(c[1], c[0]); });
        if (ring.length >= 3) addRegion(ring, p.name || "Region " + (regions.length + 1));
      } else if (g.type === "Point" && (p.role === "start" || p.role === "end") && p.robot >= 1) {
        own[p.robot - 1] = own[p.robot - 1] || {};
        own[p.robot - 1][p.role] = L.latLng(g.coordinates[1], g.coordinates[0]);
      }
    });
    if (Array.isArray(initial.depot)) placeDepot(L.latLng(initial.depot[1], initial.depot[0]));
  }
  var n = Math.max(1, budgets.length, Object.keys(own).length ? Math.max.apply(null, Object.keys(own).map(Number)) + 1 : 0);
  for (var k = 0; k < Math.min(n, maxRobots); k++) addRobot(budgets[k] || "");
  Object.keys(own).forEach(function (key) {
    var k = +key;
    if (k >= robots.length) return;
    robots[k].own = true;
    if (own[k].start) placeOwn(k, "start", own[k].start);
    if (own[k].end) placeOwn(k, "end", own[k].end);
  });
  renderRobots();
  if (regions.length) {
    var b = L.featureGroup(regions.map(function (r) { return r.layer; })).getBounds();
    if (b.isValid()) map.fitBounds(b.pad(0.3));
  }
  say(initial ? "Your drawing is back: correct what the message above says, then start again." : "");
})();

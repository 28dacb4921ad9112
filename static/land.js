// The land under a map that shows no scenario yet (the start page's drawing and upload maps), as the
// scenarios' maps draw theirs (app/maps.py): loaded in <head>, after Leaflet, so every page script can call it.
(function () {
  "use strict";
  window.tourprefViewLand = function (map) {
    if (!map.getPane("land")) map.createPane("land").style.zIndex = 350;
    var layer = null, loaded = null, seq = 0;
    function refresh() {
      var view = map.getBounds();
      if (loaded && loaded.contains(view)) return;
      var area = view.pad(1), mine = ++seq;
      var q = "?west=" + Math.max(area.getWest(), -180) + "&south=" + Math.max(area.getSouth(), -90) +
        "&east=" + Math.min(area.getEast(), 180) + "&north=" + Math.min(area.getNorth(), 90);
      fetch("/land.geojson" + q).then(function (r) { return r.ok ? r.json() : null; }).then(function (f) {
        if (!f || mine !== seq) return;  // a later view's answer wins
        if (layer) map.removeLayer(layer);
        layer = L.geoJSON(f, {
          pane: "land", interactive: false, attribution: f.properties.attribution,
          style: function (feat) { return feat.properties.style; }
        }).addTo(map);
        loaded = area;
      });
    }
    map.on("moveend", refresh);
    if (map._loaded) refresh();
  };
})();

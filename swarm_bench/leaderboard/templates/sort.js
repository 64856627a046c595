(function () {
  "use strict";
  // Click a header to sort by that column; a second click reverses the order. Number
  // columns (data-type="number") compare the numeric data-sort values; empty values go
  // last in both directions. Ties keep the current order (stable sort).
  var table = document.getElementById("leaderboard");
  if (!table || !table.tHead || !table.tBodies.length) { return; }
  var body = table.tBodies[0];
  var heads = table.tHead.rows[0].cells;

  function key(row, col, numeric) {
    var v = row.cells[col].getAttribute("data-sort");
    if (v === null) { v = row.cells[col].textContent; }
    if (!numeric) { return v; }
    return v === "" ? NaN : Number(v);
  }

  function sortBy(col) {
    var th = heads[col];
    var numeric = th.getAttribute("data-type") === "number";
    var dir = th.getAttribute("aria-sort") === "ascending" ? "descending" : "ascending";
    for (var i = 0; i < heads.length; i++) { heads[i].removeAttribute("aria-sort"); }
    th.setAttribute("aria-sort", dir);
    var sign = dir === "ascending" ? 1 : -1;
    var rows = Array.prototype.slice.call(body.rows).map(function (r, i) {
      return { row: r, index: i, key: key(r, col, numeric) };
    });
    rows.sort(function (a, b) {
      var c;
      if (numeric) {
        var am = isNaN(a.key), bm = isNaN(b.key);
        if (am || bm) {
          c = am === bm ? 0 : (am ? 1 : -1);
          return c !== 0 ? c : a.index - b.index;
        }
        c = a.key < b.key ? -1 : (a.key > b.key ? 1 : 0);
      } else {
        c = a.key < b.key ? -1 : (a.key > b.key ? 1 : 0);
      }
      return c !== 0 ? sign * c : a.index - b.index;
    });
    rows.forEach(function (o) { body.appendChild(o.row); });
  }

  Array.prototype.forEach.call(heads, function (th, col) {
    th.addEventListener("click", function () { sortBy(col); });
  });
})();

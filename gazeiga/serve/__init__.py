"""The served review: `gazeiga serve` gives each rater a link (`tokens`), records their votes as they
are given and runs the study by itself (`study`), and shows the operator the panel (`panel`); the ASGI
app itself is `app`. A front end beside `gazeiga.cli`: it imports `gazeiga.review` and below."""

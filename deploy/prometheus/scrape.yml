# A Prometheus scrape job for a museum's kiosks. Each kiosk serves its
# metrics on [metrics] listen (kiosk.toml); bind it to an address the
# Prometheus server reaches (or scrape through an ssh tunnel or a
# node-local agent), then list the kiosks here.
scrape_configs:
  - job_name: lianpu
    scrape_interval: 30s
    static_configs:
      - targets: ["kiosk-hall-1:9477", "kiosk-hall-2:9477"]
        labels:
          museum: "example"
rule_files:
  - lianpu-alerts.yml

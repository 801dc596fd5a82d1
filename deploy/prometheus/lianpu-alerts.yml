# Alerts for a fleet of Lianpu kiosks (metric names: player/src/metrics.rs).
groups:
  - name: lianpu
    rules:
      - alert: KioskDown
        expr: up{job="lianpu"} == 0
        for: 5m
        annotations:
          summary: "{{ $labels.instance }}: the player does not answer (down, or the kiosk is off)"
      - alert: KioskRestarting
        expr: changes(lianpu_start_time_seconds[1h]) > 3
        annotations:
          summary: "{{ $labels.instance }}: the player restarted {{ $value }} times in an hour"
      - alert: KioskMissingFrames
        expr: rate(lianpu_deadline_misses_total[10m]) / rate(lianpu_frames_total[10m]) > 0.05
        for: 10m
        annotations:
          summary: "{{ $labels.instance }}: more than 5% of frames miss their display refresh"
      - alert: KioskPanelGone
        expr: lianpu_panel_connected == 0
        for: 5m
        annotations:
          summary: "{{ $labels.instance }}: the button panel is not connected"
      - alert: KioskImportFailed
        expr: increase(lianpu_imports_total{result="refused"}[1h]) > 0
        annotations:
          summary: "{{ $labels.instance }}: a pack was refused (the staff screen and the log say why)"

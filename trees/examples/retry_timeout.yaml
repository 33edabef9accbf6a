# Retry and timeout against scripted leaves: the first attempt fails, the second succeeds;
# the slow branch is cut by its timeout and the fallback succeeds.
name: retry_timeout
root:
  sequence:
    name: main
    children:
      - retry:
          attempts: 3
          children:
            - scripted: {name: flaky, statuses: [running, failure, running, success]}
      - selector:
          name: slow_or_fallback
          children:
            - timeout:
                duration_s: 0.2
                children:
                  - wait: {name: slow, duration_s: 5.0}
            - success: {name: fallback}

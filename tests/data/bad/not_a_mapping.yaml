# expect: expected a mapping of keys
- just
- a list

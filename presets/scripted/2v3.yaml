# Scripted defenders' settings for cases without a file of their own (policies/settings.py):
# assign with its code defaults, and lookahead with assign alone (it then flies assign).
assign: {}
lookahead:
  variants:
    - {}

"""Off-policy evaluation on the study (``wbt off-policy``): what would riders' well-being and trust
have been under another scooter policy?"""

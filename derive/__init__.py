"""flexarm.derive"""

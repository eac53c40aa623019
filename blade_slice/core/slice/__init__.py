"""The plane cut: classification, face split, caps and attribute transfer."""

"""The paper's beams as configuration files (Table 1 data; structures of section 5)."""

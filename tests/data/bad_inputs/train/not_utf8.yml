default:
  algo: Ã(
